"""The AUTO-07p equations file compiles with gfortran and its FUNC equals the System
(skipped where gfortran is not installed)."""
import math
import shutil
import subprocess

import numpy as np
import pytest

from casfsi.analysis.export import auto_par_index, export_auto
from casfsi.model.lagrange import system_from_case

pytestmark = pytest.mark.skipif(shutil.which("gfortran") is None or shutil.which("cc") is None,
                                reason="needs gfortran and a C compiler")

DRIVER = """
PROGRAM DRIVE
  IMPLICIT NONE
  INTEGER, PARAMETER :: NDIM = {ndim}, NP = {npar}
  DOUBLE PRECISION :: U(NDIM), PAR(36), F(NDIM), DFDU(NDIM, NDIM), DFDP(NDIM, 36)
  INTEGER :: ICP(2), I
  READ (*, *) U
  READ (*, *) PAR
  ICP = (/ 1, 11 /)
  DFDU = 0D0
  DFDP = 0D0
  CALL FUNC(NDIM, U, ICP, PAR, 2, F, DFDU, DFDP)
  WRITE (*, '(ES25.17)') F
  WRITE (*, '(ES25.17)') DFDU
  WRITE (*, '(ES25.17)') (DFDP(:, I), I = 1, 11)
END PROGRAM DRIVE
"""


def test_auto_fortran_func_equals_the_system(tmp_path):
    plate = system_from_case("plate-pulsatile", compile=False)
    files = export_auto(plate, tmp_path, "plate", start_orbit=False)   # FUNC only
    nx, npar = plate.n_states, plate.n_params
    ndim = nx + 2
    (tmp_path / "drive.f90").write_text(DRIVER.format(ndim=ndim, npar=npar))
    subprocess.run(["cc", "-O1", "-c", str(files["auto_c"]), "-o", str(tmp_path / "auto.o")],
                   check=True, capture_output=True)
    subprocess.run(["gfortran", "-O1", str(files["f90"]), str(tmp_path / "drive.f90"),
                    str(tmp_path / "auto.o"), "-lm", "-o", str(tmp_path / "drive")],
                   check=True, capture_output=True, cwd=tmp_path)
    omega, t = 12.0, 0.37
    p = plate.params({"flow.U": 5.0, "flow.Omega": omega})
    par = np.zeros(36)
    for i, v in enumerate(p):
        par[auto_par_index(i) - 1] = v
    x = np.random.default_rng(4).normal(size=nx) * 1e-3
    u = np.concatenate([x, [math.sin(omega * t), math.cos(omega * t)]])
    stdin = " ".join(f"{v:.17e}" for v in u) + "\n" + " ".join(f"{v:.17e}" for v in par) + "\n"
    out = subprocess.run([str(tmp_path / "drive")], input=stdin, capture_output=True, text=True,
                         check=True).stdout.split()
    vals = np.array([float(v) for v in out])
    f, J = vals[:ndim], vals[ndim:ndim + ndim * ndim].reshape(ndim, ndim, order="F")
    Jp = vals[ndim + ndim * ndim:].reshape(11, ndim).T
    ref = plate.f(t, x, p)
    # same arithmetic in generated C; printing with 17 digits: agreement to rounding
    np.testing.assert_allclose(f[:nx], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(f[nx:], [omega * u[nx + 1], -omega * u[nx]], rtol=1e-12, atol=1e-14)
    Jref = plate.dfdx(t, x, p)
    np.testing.assert_allclose(J[:nx, :nx], Jref, rtol=1e-10, atol=1e-10 * np.abs(Jref).max())
    # ∂f/∂(flow.U) in PAR(1): the System's own parameter Jacobian at the same point
    iU = plate.param_index("flow.U")
    JpU = plate.dfdp(t, x, p)[:, iU]
    np.testing.assert_allclose(Jp[:nx, auto_par_index(iU) - 1], JpU, rtol=1e-9,
                               atol=1e-10 * np.abs(JpU).max())
