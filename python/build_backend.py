"""PEP 517 build backend of the cobot_track package: maturin's, after pointing the MuJoCo
binding's build at the C library of the `mujoco==3.17.0` wheel installed in the build
environment (pyproject.toml lists it in [build-system] requires).

The Rust binding (mujoco-rs) links against a folder holding an unversioned `libmujoco.so`
named by MUJOCO_DYNAMIC_LINK_DIR; the wheel ships `libmujoco.so.3.17.0` only, so a symbolic
link to it is made in target/mujoco-link/. At run time the module finds the library of the
mujoco wheel installed beside it (rpath $ORIGIN/../mujoco, see build.rs): no system MuJoCo.
"""
import importlib.util
import os
import pathlib

import maturin

LIBRARY = "libmujoco.so.3.17.0"


def _link_mujoco():
    if os.environ.get("MUJOCO_DYNAMIC_LINK_DIR"):
        return
    spec = importlib.util.find_spec("mujoco")
    if spec is None or spec.origin is None:
        raise RuntimeError("building cobot_track needs the mujoco==3.17.0 wheel in the build environment")
    lib = pathlib.Path(spec.origin).parent / LIBRARY
    if not lib.is_file():
        raise RuntimeError(f"the mujoco package at {lib.parent} has no {LIBRARY}: install mujoco==3.17.0")
    here = pathlib.Path(__file__).resolve().parent
    link_dir = here / "target" / "mujoco-link"
    link_dir.mkdir(parents=True, exist_ok=True)
    link = link_dir / "libmujoco.so"
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(lib)
    os.environ["MUJOCO_DYNAMIC_LINK_DIR"] = str(link_dir)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    _link_mujoco()
    return maturin.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    _link_mujoco()
    return maturin.build_editable(wheel_directory, config_settings, metadata_directory)


def build_sdist(sdist_directory, config_settings=None):
    return maturin.build_sdist(sdist_directory, config_settings)


get_requires_for_build_wheel = maturin.get_requires_for_build_wheel
get_requires_for_build_editable = getattr(maturin, "get_requires_for_build_editable", maturin.get_requires_for_build_wheel)
get_requires_for_build_sdist = maturin.get_requires_for_build_sdist
prepare_metadata_for_build_wheel = maturin.prepare_metadata_for_build_wheel
prepare_metadata_for_build_editable = getattr(
    maturin, "prepare_metadata_for_build_editable", maturin.prepare_metadata_for_build_wheel
)
