"""The built wheel carries every data file the code reads, and works outside a checkout."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA_FILES = {
    "controllers/gains.toml",
    "controllers/estimator.toml",
    "gait_opt/defaults.toml",
    "exotools_models/atalante.toml",
    "exotools_models/patient.toml",
    "exotools_models/talos.toml",
    "exotools_models/talos_gains.toml",
    "exotools/crosscheck/terms.toml",
}
#: every import package of the checkout (a folder with an __init__.py under these roots)
PACKAGES = {
    str(init.parent.relative_to(ROOT))
    for root in ("exotools", "gait_opt", "controllers")
    for init in (ROOT / root).rglob("__init__.py")
}


def _wheel(tmp_path) -> Path:
    """The checkout built into a wheel under tmp_path/dist."""
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path / "dist"), str(ROOT)],
        check=True, capture_output=True, timeout=600,
    )  # fmt: skip
    (wheel,) = (tmp_path / "dist").glob("exotools-*.whl")
    return wheel


def test_the_wheel_ships_its_data_files_and_loads_them_outside_a_checkout(tmp_path):
    wheel = _wheel(tmp_path)
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        assert names >= DATA_FILES
        shipped = {str(Path(n).parent) for n in names if n.endswith("__init__.py")}
        assert shipped >= PACKAGES, PACKAGES - shipped  # a package left out fails on import
        z.extractall(site)
    code = (
        "from controllers.config import load_gains; from exotools import paths; "
        "from gait_opt.options import load_options; from exotools.model.params import nominal_spec; "
        "g = load_gains(); load_options(); nominal_spec(); "
        "print(paths.DEVICE_FILE, g.pd.kp)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    device_file = Path(out.stdout.split()[0])
    assert device_file.is_relative_to(site) and device_file.exists()


def test_the_wheel_installed_in_a_fresh_venv_runs_without_the_source_tree(tmp_path):
    """The wheel, pip-installed into a new virtual env (its dependencies seen through a path
    entry to this env's site-packages, whose editable hook does not run there), works from a
    folder outside the checkout: `--help`, `gait check` on a one-gait library and
    `gait stability --help`."""
    import json
    import site
    import venv

    wheel = _wheel(tmp_path)
    fresh = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(fresh)
    python = fresh / "bin" / "python"
    (site_dir,) = (fresh / "lib").glob("python3*/site-packages")
    import pinocchio

    # cmeel's packages (pin, eigenpy, example-robot-data) sit in a prefix that a .pth of this
    # env's site-packages adds: name it, as that .pth does not run from a path entry
    cmeel = Path(pinocchio.__file__).resolve().parents[1]
    (site_dir / "deps.pth").write_text("\n".join([*site.getsitepackages(), str(cmeel)]) + "\n")
    subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    library = json.loads((ROOT / "results" / "library.json").read_text())
    library["gaits"] = library["gaits"][4:5]
    (tmp_path / "tiny.json").write_text(json.dumps(library))
    env = {"PATH": f"{fresh / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)}
    where = subprocess.run(
        [str(python), "-c", "import exotools, gait_opt; print(exotools.__file__, gait_opt.__file__)"],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert where.returncode == 0, where.stderr
    assert str(ROOT) not in where.stdout and str(fresh) in where.stdout, where.stdout
    exotools = str(fresh / "bin" / "exotools")
    for args in (["--help"], ["gait", "check", "tiny.json"], ["gait", "stability", "--help"]):
        r = subprocess.run(
            [exotools, *args], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300
        )
        assert r.returncode == 0, (args, r.stdout, r.stderr)
