"""The ROS 2 package in ``ros2/`` fits the node it wraps, checked without ROS: ``package.xml`` with
``xml.etree``, ``setup.py`` and the launch file with ``ast``, the parameters file with PyYAML against the
parameters ``viden.deploy.ros2`` declares."""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

import viden
from viden.deploy import ros2

REPO = Path(__file__).resolve().parents[2]
PKG = REPO / "ros2"
LAUNCH = PKG / "launch" / "viden_runner.launch.py"
PARAMS = PKG / "config" / "viden_runner.yaml"


def _package_xml() -> ET.Element:
    return ET.parse(PKG / "package.xml").getroot()


def _call(path: Path, name: str) -> ast.Call:
    """The one call of ``name`` (a plain name) in the file."""
    calls = [
        n
        for n in ast.walk(ast.parse(path.read_text()))
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == name
    ]
    assert len(calls) == 1, f"{path.name}: {len(calls)} calls of {name}, expected one"
    return calls[0]


def _constants(path: Path) -> dict[str, object]:
    """The module-level constants (NAME = literal) of a file."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                out[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                continue
    return out


def _keywords(call: ast.Call, path: Path) -> dict[str, object]:
    """A call's keyword arguments, with names of the module's constants and f-strings of them resolved."""
    consts = _constants(path)

    def value(node):
        if isinstance(node, ast.Name) and node.id in consts:
            return consts[node.id]
        if isinstance(node, ast.JoinedStr):
            return "".join(str(value(v.value)) if isinstance(v, ast.FormattedValue) else v.value for v in node.values)
        if isinstance(node, (ast.List, ast.Tuple)):
            return [value(e) for e in node.elts]
        if isinstance(node, ast.Dict):
            return {value(k): value(v) for k, v in zip(node.keys, node.values)}
        try:
            return ast.literal_eval(node)
        except ValueError:
            return ast.unparse(node)

    return {k.arg: value(k.value) for k in call.keywords}


def test_package_xml_is_an_ament_python_package_of_videns_version():
    root = _package_xml()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "viden_ros" and root.findtext("version") == viden.__version__
    assert root.findtext("license") == "Apache-2.0"  # as pyproject.toml and LICENSE
    assert root.find("maintainer").get("email") and root.findtext("description").strip()
    assert root.findtext("export/build_type") == "ament_python"


def test_package_xml_depends_on_every_message_package_the_node_uses():
    depends = {e.text for e in _package_xml().findall("exec_depend")}
    sources = [REPO / "src" / "viden" / "deploy" / name for name in ("ros2.py", "messages.py")]
    used = {m for path in sources for m in re.findall(r'"(\w+)/msg/\w+"', path.read_text())}
    assert used >= {"sensor_msgs", "nav_msgs", "geometry_msgs", "vision_msgs", "std_msgs", "builtin_interfaces"}
    assert used | {"rclpy"} <= depends
    launch_imports = {
        (n.module or "").split(".")[0] for n in ast.walk(ast.parse(LAUNCH.read_text())) if isinstance(n, ast.ImportFrom)
    }
    assert launch_imports == {"launch", "launch_ros"} and launch_imports <= depends


def test_setup_installs_the_executable_the_launch_file_and_the_parameters():
    setup = _keywords(_call(PKG / "setup.py", "setup"), PKG / "setup.py")
    name = _package_xml().findtext("name")
    assert setup["name"] == name and setup["version"] == viden.__version__
    assert setup["entry_points"] == {"console_scripts": ["viden_runner = viden.deploy.ros2:main"]}
    assert callable(ros2.main)  # the entry point exists (importable without ROS: rclpy only inside main)
    files = dict(setup["data_files"])
    assert files["share/ament_index/resource_index/packages"] == [f"resource/{name}"]
    assert (PKG / "resource" / name).is_file()  # the ament index marker
    assert files[f"share/{name}"] == ["package.xml"]
    assert "glob('launch/*.launch.py')" in str(files[f"share/{name}/launch"]) and LAUNCH.is_file()
    assert "glob('config/*.yaml')" in str(files[f"share/{name}/config"]) and PARAMS.is_file()
    cfg = (PKG / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{name}" in cfg and f"script_dir=$base/lib/{name}" in cfg  # where ros2 run looks


def test_the_launch_file_starts_the_installed_executable_with_the_packages_parameters_file():
    node = _keywords(_call(LAUNCH, "Node"), LAUNCH)
    setup = _keywords(_call(PKG / "setup.py", "setup"), PKG / "setup.py")
    executable = setup["entry_points"]["console_scripts"][0].split(" = ")[0]
    assert node["package"] == _package_xml().findtext("name") and node["executable"] == executable
    assert node["name"] == ros2.NODE_NAME  # the parameters file's top key
    default = ast.unparse(_call(LAUNCH, "PathJoinSubstitution"))  # the package's installed parameters file
    assert default == f"PathJoinSubstitution([FindPackageShare(PACKAGE), 'config', '{PARAMS.name}'])"
    arguments = [
        ast.literal_eval(c.args[0])
        for c in ast.walk(ast.parse(LAUNCH.read_text()))
        if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "DeclareLaunchArgument"
    ]
    assert arguments == ["params_file", "artifact", "robot", "use_sim_time"]
    assert set(_constants(LAUNCH)["OVERRIDES"]) <= set(ros2.PARAMETERS)  # overrides are node parameters


def test_the_parameters_file_holds_every_parameter_the_node_declares_at_its_default():
    doc = yaml.safe_load(PARAMS.read_text())
    assert list(doc) == [ros2.NODE_NAME] and list(doc[ros2.NODE_NAME]) == ["ros__parameters"]
    params = doc[ros2.NODE_NAME]["ros__parameters"]
    assert sorted(params) == sorted(ros2.PARAMETERS)  # nothing the node does not declare, nothing missing
    for name, default in ros2.PARAMETERS.items():
        assert type(params[name]) is type(default), f"{name}: {params[name]!r} is not a {type(default).__name__}"
        assert params[name] == default, name


@pytest.mark.parametrize("name", ["runner", "qos"])
def test_the_parameters_files_values_are_ones_the_node_accepts(name):
    params = yaml.safe_load(PARAMS.read_text())[ros2.NODE_NAME]["ros__parameters"]
    if name == "runner":
        assert ros2.runner_parameter(params["runner"], params["robot"]) == {"robot": "go2"}
    else:
        assert ros2.qos_settings(params["qos_reliability"], params["qos_depth"])["reliability"] == "best_effort"
