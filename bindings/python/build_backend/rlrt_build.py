"""rlrt's PEP 517 build backend: maturin's, after bundling the default env plugins.

A wheel of ``rlrt`` carries its own copies of the default env plugins (``rlrt.make`` finds them
without ``RLRT_PLUGIN_PATH``). They are separate cdylib crates of the rlrt workspace, which maturin
does not build, so before ``build_wheel`` and ``build_editable`` this backend builds them with
cargo, in the profile maturin builds the extension in (the host refuses a plugin built in another
profile), strips their debug info and copies them into ``<python-source>/rlrt/plugins/``; then it
hands over to maturin. The metadata hooks first check that the plugin crates are there, with an
error that names a command that works; every other hook is maturin's own.

The plugins are the path dev-dependencies of ``rlrt-python`` (``bindings/python/Cargo.toml``), the
one list of them: as path dependencies they also travel in the sdist that maturin writes.

Run as a script (``python build_backend/rlrt_build.py`` from ``bindings/python``) it only bundles
the plugins; ``build-wheel.sh`` does that before ``maturin build``.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any, Mapping


def _maturin():
    """maturin's PEP 517 backend, imported only by the hooks (bundling needs only cargo)."""
    import maturin

    return maturin


def get_requires_for_build_wheel(config_settings: Mapping[str, Any] | None = None) -> list[str]:
    """PEP 517 hook: maturin's."""
    return _maturin().get_requires_for_build_wheel(config_settings)


def get_requires_for_build_editable(
    config_settings: Mapping[str, Any] | None = None,
) -> list[str]:
    """PEP 660 hook: maturin's."""
    return _maturin().get_requires_for_build_editable(config_settings)


def get_requires_for_build_sdist(config_settings: Mapping[str, Any] | None = None) -> list[str]:
    """PEP 517 hook: maturin's."""
    return _maturin().get_requires_for_build_sdist(config_settings)


def prepare_metadata_for_build_wheel(
    metadata_directory: str, config_settings: Mapping[str, Any] | None = None
) -> str:
    """PEP 517 hook: maturin's, once the plugin crates are known to be there (maturin's own
    error for a missing crate names no fix)."""
    _or_exit(_Workspace, ".")
    return _maturin().prepare_metadata_for_build_wheel(metadata_directory, config_settings)


def prepare_metadata_for_build_editable(
    metadata_directory: str, config_settings: Mapping[str, Any] | None = None
) -> str:
    """PEP 660 hook: maturin's, once the plugin crates are known to be there."""
    _or_exit(_Workspace, ".")
    return _maturin().prepare_metadata_for_build_editable(metadata_directory, config_settings)


def build_sdist(sdist_directory: str, config_settings: Mapping[str, Any] | None = None) -> str:
    """PEP 517 hook: maturin's (the sdist holds sources only; its wheel build bundles)."""
    return _maturin().build_sdist(sdist_directory, config_settings)


#: The cargo package whose path dev-dependencies are the plugins a wheel bundles.
PACKAGE = "rlrt-python"

#: What works when this source tree cannot build the plugins.
WORKING_INSTALL = (
    "install from an rlrt checkout instead: `pip install bindings/python` from the repository "
    "root, or `bindings/python/build-wheel.sh` and `pip install target/wheels/rlrt-*.whl`"
)


class BundleError(RuntimeError):
    """The default env plugins could not be built or copied into the package."""


def _pyproject(project: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ModuleNotFoundError:
            raise BundleError(
                "reading pyproject.toml needs Python 3.11 or later, or `pip install tomli`"
            ) from None

    with open(project / "pyproject.toml", "rb") as f:
        return tomllib.load(f)


def _profile(config_settings: Mapping[str, Any] | None) -> str:
    """The cargo profile maturin builds the extension in: the ``--profile`` among maturin's PEP 517
    arguments (``MATURIN_PEP517_ARGS`` or the ``maturin.build-args`` config setting), else
    ``release``, maturin's PEP 517 default."""
    args = _maturin().get_maturin_pep517_args(config_settings)
    for i, a in enumerate(args):
        if a == "--profile" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith("--profile="):
            return a.split("=", 1)[1]
    return "release"


def _library_file(lib_name: str) -> str:
    """The file name cargo gives the cdylib ``lib_name`` on this platform."""
    if sys.platform == "win32":
        return f"{lib_name}.dll"
    if sys.platform == "darwin":
        return f"lib{lib_name}.dylib"
    return f"lib{lib_name}.so"


def _cargo(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    cargo = os.environ.get("CARGO", "cargo")
    if shutil.which(cargo) is None:
        raise BundleError(
            f"`{cargo}` was not found: building rlrt needs the Rust toolchain (https://rustup.rs)"
        )
    print(f"rlrt_build: running `{shlex.join([cargo, *args])}`", flush=True)
    return subprocess.run([cargo, *args], cwd=cwd, text=True, stdout=subprocess.PIPE)


class _Workspace:
    """The rlrt workspace of the Python project ``project`` (the directory of
    ``pyproject.toml``): its manifest, where the plugins go, and the plugin crates."""

    def __init__(self, project: Path | str):
        project = Path(project).resolve()
        maturin_cfg = _pyproject(project).get("tool", {}).get("maturin", {})
        self.project = project
        self.manifest = project / maturin_cfg.get("manifest-path", "Cargo.toml")
        #: Where the wheel's plugins go: ``<python-source>/rlrt/plugins/``.
        self.dest = project / maturin_cfg.get("python-source", ".") / "rlrt" / "plugins"
        meta = _cargo(
            [
                "metadata",
                "--format-version",
                "1",
                "--no-deps",
                "--manifest-path",
                str(self.manifest),
            ],
            project,
        )
        if meta.returncode != 0:
            raise BundleError(
                f"cargo could not read the rlrt workspace of {self.manifest} (its error is "
                f"above), so the default env plugins cannot be built for the wheel; "
                f"{WORKING_INSTALL}"
            )
        metadata = json.loads(meta.stdout)
        members = {p["name"]: p for p in metadata["packages"]}
        if PACKAGE not in members:
            raise BundleError(
                f"{self.manifest} is not the manifest of {PACKAGE}; {WORKING_INSTALL}"
            )
        #: The plugin packages: the path dev-dependencies of rlrt-python.
        self.plugins = [
            d["name"]
            for d in members[PACKAGE]["dependencies"]
            if d["kind"] == "dev" and d.get("path")
        ]
        missing = [p for p in self.plugins if p not in members]
        if not self.plugins or missing:
            raise BundleError(
                f"the plugin crates {missing or '(none listed)'} are not members of the workspace "
                f"at {metadata['workspace_root']}; {WORKING_INSTALL}"
            )
        #: Each plugin's cdylib name (``rlrt_cartpole``).
        self.libs = {
            p: next(t["name"] for t in members[p]["targets"] if "cdylib" in t["crate_types"])
            for p in self.plugins
        }
        self.target_dir = Path(metadata["target_directory"])


def bundle_plugins(project: Path | str = ".", profile: str = "release") -> list[Path]:
    """Builds the default env plugins in ``profile`` and copies them, with their debug info
    stripped, into ``<python-source>/rlrt/plugins/`` of the Python project ``project`` (the
    directory of ``pyproject.toml``), replacing any plugins there. Returns the copied files.

    Raises :class:`BundleError`, naming a command that works, when the rlrt workspace that holds
    the plugin crates is not there (an sdist without them) or cargo fails.
    """
    ws = _Workspace(project)
    manifest, dest, wanted = ws.manifest, ws.dest, ws.plugins
    build = ["build", "--manifest-path", str(manifest), "--profile", profile]
    for p in wanted:
        build += ["-p", p]
    if _cargo(build, ws.project).returncode != 0:
        raise BundleError(
            f"`cargo build` of the default env plugins {wanted} failed (its error is above)"
        )

    out_dir = ws.target_dir / ("debug" if profile == "dev" else profile)
    dest.mkdir(parents=True, exist_ok=True)
    for old in dest.iterdir():
        if old.is_file():
            old.unlink()
    strip = shutil.which("strip")
    copied = []
    for p in wanted:
        src = out_dir / _library_file(ws.libs[p])
        if not src.is_file():
            raise BundleError(f"cargo built {p} but {src} is not there")
        shutil.copy2(src, dest / src.name)
        if strip is not None and sys.platform.startswith("linux"):
            subprocess.run([strip, "--strip-debug", str(dest / src.name)], check=True)
        copied.append(dest / src.name)
    print(f"rlrt_build: bundled {', '.join(f.name for f in copied)} into {dest}", flush=True)
    return copied


def _or_exit(f: Any, *args: Any) -> Any:
    """``f(*args)``, or the exit of the build with the message of its :class:`BundleError`."""
    try:
        return f(*args)
    except BundleError as e:
        sys.stderr.write(f"\nerror: rlrt: {e}\n\n")
        sys.exit(1)


def _bundle_or_exit(config_settings: Mapping[str, Any] | None) -> None:
    _or_exit(bundle_plugins, ".", _profile(config_settings))


def build_wheel(
    wheel_directory: str,
    config_settings: Mapping[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    """PEP 517 ``build_wheel``: bundles the default env plugins, then maturin's."""
    _bundle_or_exit(config_settings)
    return _maturin().build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(
    wheel_directory: str,
    config_settings: Mapping[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    """PEP 660 ``build_editable``: bundles the default env plugins (into the source tree, which
    the editable install imports from), then maturin's."""
    _bundle_or_exit(config_settings)
    return _maturin().build_editable(wheel_directory, config_settings, metadata_directory)


if __name__ == "__main__":
    # `python build_backend/rlrt_build.py [PROFILE]`: bundle only (build-wheel.sh).
    try:
        bundle_plugins(Path(__file__).resolve().parent.parent, *sys.argv[1:2])
    except BundleError as e:
        sys.exit(f"error: rlrt: {e}")
