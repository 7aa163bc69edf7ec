"""Every package's package.xml declares exactly the packages its modules import.

The packages are those of src/*/package.xml and examples/*/package.xml, so a new package is
checked without a change here.
For each, the imports of its Python files outside test/ (setup.py excepted: setuptools builds the
package, it is no run-time dependency) are collected with ``ast``, inside functions too. Each
imported top-level module that is neither the standard library (``sys.stdlib_module_names``) nor
the package itself is a run-time dependency, under the name of its ROS package (the workspace's
packages, rclpy and the message packages are their own modules) or, for the Python libraries from
outside ROS, under the rosdep key of :data:`NON_ROS_KEYS`. The ``<depend>`` and ``<exec_depend>``
entries of package.xml must be that set: a missing entry fails, and so does an entry nothing
imports. A library that has no rosdep key cannot be an entry: package.xml names it in a comment
instead.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGE_XMLS = sorted(SRC.glob('*/package.xml')) + sorted((ROOT / 'examples').glob('*/package.xml'))

# Imported top-level module -> rosdep key, for the libraries that are not ROS packages; None for
# a library without a key (rosdep's lists have mcap-ros2-support but not mcap itself:
# requirements.txt installs it; likewise dask and distributed, pinned together there, and numba,
# pinned with the numpy it supports, and llvmlite, numba's code generator, pinned with it; optuna,
# the parameter search of scripts/tune.sh, pinned there too).
NON_ROS_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'mcap': None,
    'foxglove': None,
    'websockets': 'python3-websockets',
    'dask': None,
    'distributed': None,
    'numba': None,
    'llvmlite': None,
    'optuna': None,
}
RUN_DEPEND_TAGS = ('depend', 'exec_depend')


def package_name(package_xml: Path) -> str:
    return ET.parse(package_xml).getroot().findtext('name').strip()  # type: ignore[union-attr]  # a package has one


def comments(package_xml: Path) -> str:
    """The text of every comment of package.xml, joined."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.parse(package_xml, parser=parser).getroot()
    return '\n'.join(element.text or '' for element in root.iter(ET.Comment))  # type: ignore[arg-type]  # ET.Comment


def declared_run_dependencies(package_xml: Path) -> set[str]:
    """The keys of the ``<depend>`` and ``<exec_depend>`` entries."""
    root = ET.parse(package_xml).getroot()
    return {element.text.strip()  # type: ignore[union-attr]  # an entry has its key
            for tag in RUN_DEPEND_TAGS for element in root.findall(tag)}


def module_files(package_dir: Path) -> list[Path]:
    """The package's Python files, without its tests and without setup.py."""
    return sorted(path for path in package_dir.rglob('*.py')
                  if path.relative_to(package_dir).parts[0] != 'test'
                  and path != package_dir / 'setup.py')


# A string 'package.module:Class' names a class a module imports at run time (importlib, as the
# bring-up resolves the node classes it composes).
IMPORT_TARGET = re.compile(r'^([a-z_]\w*)(\.\w+)+:[A-Z]\w*(\.\w+)*$')


def imported_top_level(path: Path) -> set[str]:
    """Top-level names of the absolute imports of one file (relative imports are the package's
    own modules), and of the 'module:Class' strings it resolves at run time."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), filename=str(path))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            target = IMPORT_TARGET.match(node.value)
            if target:
                names.add(target.group(1))
        elif isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split('.')[0])  # type: ignore[union-attr]  # level 0: a module
    return names


def imported_dependencies(package_xml: Path) -> dict[str, list[str]]:
    """Imported top-level module (outside the standard library and the package itself) -> the
    files (relative to the package) that import it."""
    package_dir = package_xml.parent
    own = package_name(package_xml)
    imported: dict[str, list[str]] = {}
    for path in module_files(package_dir):
        for module in imported_top_level(path):
            if module not in sys.stdlib_module_names and module != own:
                imported.setdefault(module, []).append(str(path.relative_to(package_dir)))
    return imported


def test_the_packages_are_found():
    names = {package_name(p) for p in PACKAGE_XMLS}
    assert {'wmr_common', 'wmr_dynamics_sim', 'wmr_trajectory', 'wmr_controllers',
            'wmr_supervisor', 'wmr_analysis', 'wmr_tools'} <= names
    for package_xml in PACKAGE_XMLS:
        assert package_name(package_xml) == package_xml.parent.name
    assert {'wmr_nav2_peer', 'wmr_kanayama'} <= names


@pytest.mark.parametrize('package_xml', PACKAGE_XMLS, ids=lambda p: p.parent.name)
def test_package_xml_declares_exactly_the_imported_packages(package_xml):
    imported = imported_dependencies(package_xml)
    required = {NON_ROS_KEYS.get(module, module): files for module, files in imported.items()
                if NON_ROS_KEYS.get(module, module) is not None}
    declared = declared_run_dependencies(package_xml)
    missing = {key: required[key] for key in sorted(set(required) - declared)}
    unused = sorted(declared - set(required))
    assert not missing and not unused, (
        f'{package_xml.relative_to(SRC.parent)}: missing run dependencies (key: importing files) '
        f'{missing}; declared but imported by no module {unused}')
    unnamed = sorted(module for module in imported
                     if NON_ROS_KEYS.get(module, module) is None
                     and module not in comments(package_xml))
    assert not unnamed, (f'{package_xml.relative_to(SRC.parent)}: imports {unnamed}, which have '
                         'no rosdep key: say in a comment of package.xml how they are installed')


def test_the_import_scan_sees_imports_inside_functions_and_skips_relative_ones(tmp_path):
    source = tmp_path / 'module.py'
    source.write_text('import os.path\nimport numpy as np\nfrom . import sibling\n'
                      'from nav_msgs.msg import Odometry\n'
                      'def late():\n    from mcap.writer import Writer\n'
                      "NODE = 'wmr_bag.recorder_node:RecorderNode'\n"
                      "TEXT = 'not: an import'\n", encoding='utf-8')
    assert imported_top_level(source) == {'os', 'numpy', 'nav_msgs', 'mcap', 'wmr_bag'}
