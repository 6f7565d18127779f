"""
Complete the ament layout of an editable pip install (``make setup``).

``setup.cfg`` makes setuptools put the console scripts in ``<prefix>/lib/redundant_imu_fdi``
(where ``ros2 run`` looks), but an editable install skips ``data_files``. This writes the
ament index marker, ``package.xml``, config and launch files into ``<prefix>/share`` and
links the scripts into ``<prefix>/bin`` so that ``redundant-imu-fdi`` is on the venv's PATH.
colcon does all of this itself from ``setup.py``.
"""
from __future__ import annotations

from pathlib import Path
import shutil
import sys

PACKAGE = 'redundant_imu_fdi'


def install(prefix: Path, source: Path) -> None:
    marker = prefix / 'share/ament_index/resource_index/packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    share = prefix / 'share' / PACKAGE
    for sub, patterns in (('config', ('*.yaml', '*.xml', '*.json')), ('launch', ('*.py',))):
        (share / sub).mkdir(parents=True, exist_ok=True)
        for pattern in patterns:
            for f in (source / sub).glob(pattern):
                shutil.copy2(f, share / sub / f.name)
    shutil.copy2(source / 'package.xml', share / 'package.xml')
    lib = prefix / 'lib' / PACKAGE
    scripts = sorted(p for p in lib.iterdir() if p.is_file())
    if not any(p.name == 'fdi_node' for p in scripts):
        raise SystemExit(
            f'install_layout: {lib}/fdi_node is missing (setup.cfg [develop] script_dir?)'
        )
    for script in scripts:
        link = prefix / 'bin' / script.name
        link.unlink(missing_ok=True)
        link.symlink_to(script)


def main() -> None:
    install(Path(sys.argv[1]).resolve(), Path(__file__).resolve().parents[2])


if __name__ == '__main__':
    main()
