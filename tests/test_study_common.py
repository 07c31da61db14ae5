"""Shared study helpers (studies/_common.py)."""
from studies._common import parse_formats


def test_parse_formats_drops_spaces_dots_and_empty_entries():
    assert parse_formats("png, .svg,pdf,") == ("png", "svg", "pdf")
    assert parse_formats("") == ()
