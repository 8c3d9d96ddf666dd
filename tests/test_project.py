"""The README's test command is the one CI runs; the package ships its type marker."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"^```(?:bash|sh)\n(.*?)^```", text, flags=re.M | re.S)


def test_ci_runs_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    blocks = [b.strip() for b in readme_commands()]
    test_blocks = [b for b in blocks if "pytest" in b]
    assert test_blocks, "README must show the test command in a ```bash block"
    test_cmd = test_blocks[0]
    assert test_cmd in ci, f".ci/run must run the README's test command exactly:\n{test_cmd}"


def test_readme_has_the_demo_command() -> None:
    blocks = [b.strip() for b in readme_commands()]
    assert any("mapcomplete demo" in b and "pip install" in b for b in blocks)


def test_py_typed_shipped() -> None:
    assert (ROOT / "src" / "mapcomplete" / "py.typed").exists()


# -- the lock files ------------------------------------------------------------------------------

LOCK_INSTALL = "python -m pip install --require-hashes -r requirements/{}.lock"
PACKAGE_INSTALL = "python -m pip install --no-deps --no-build-isolation -e ."


def _pins(lock: str) -> dict[str, str]:
    """name -> version of every ``name==version`` line of a lock, every pin hash-checked."""
    text = (ROOT / "requirements" / f"{lock}.lock").read_text(encoding="utf-8")
    pins: dict[str, str] = {}
    for block in re.split(r"\n(?=[A-Za-z0-9])", text):
        m = re.match(r"([A-Za-z0-9._-]+)==([^\s\\;]+)", block)
        if m:
            assert "--hash=sha256:" in block, f"{lock}.lock: {m.group(1)} has no hash"
            pins[re.sub(r"[-_.]+", "-", m.group(1)).lower()] = m.group(2)
    return pins


def _requirement_names(reqs: list[str]) -> set[str]:
    return {re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9._-]+", r).group(0)).lower()  # type: ignore[union-attr]
            for r in reqs}


def test_readme_and_ci_install_from_the_locks() -> None:
    blocks = [b.strip() for b in readme_commands()]
    demo = next(b for b in blocks if "mapcomplete demo" in b)
    test = next(b for b in blocks if "pytest" in b)
    assert demo.startswith(LOCK_INSTALL.format("main") + " && " + PACKAGE_INSTALL + " && ")
    assert test.startswith(LOCK_INSTALL.format("test") + " && " + PACKAGE_INSTALL + " && ")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert LOCK_INSTALL.format("test") in ci and test in ci
    # nothing else installs packages: no unpinned requirement slips in beside the lock
    for cmd in (demo, test):
        assert cmd.count("pip install") == 2


def test_locks_cover_pyproject_and_agree() -> None:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    main_pins, test_pins = _pins("main"), _pins("test")
    assert _requirement_names(project["dependencies"]) <= set(main_pins)
    extras = project["optional-dependencies"]["test"]
    assert _requirement_names(extras) <= set(test_pins)
    # the main lock is resolved inside the test lock: every shared package has one version
    assert {k: v for k, v in test_pins.items() if k in main_pins} == main_pins
    torch_pins = (ROOT / "requirements" / "torch-pins.txt").read_text(encoding="utf-8")
    for name in ("torch", "torchvision"):
        assert f"{name}=={test_pins[name]}" in torch_pins


def test_main_lock_is_the_light_install_and_test_lock_has_train_and_ros2() -> None:
    """The README's demo install (main.lock) runs the model on onnxruntime: no torch, torchvision,
    timm or onnx in it (they are the ``train`` extra); CI (test.lock) has train and ros2."""
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]
    main_pins, test_pins = _pins("main"), _pins("test")
    train, ros2 = _requirement_names(extras["train"]), _requirement_names(extras["ros2"])
    assert {"torch", "torchvision", "timm", "onnx"} <= train
    assert {"ros-rclpy", "ros-std-msgs", "ros-nav-msgs", "ros-rmw-fastrtps-cpp"} <= ros2
    assert train | ros2 <= _requirement_names(extras["test"])
    assert not (train | ros2 | {"triton"}) & set(main_pins), "main.lock must stay light"
    assert "onnxruntime" in main_pins
    assert train | ros2 <= set(test_pins)


def test_locked_versions_meet_pyproject_lower_bounds() -> None:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    pins = _pins("test")

    def as_tuple(v: str) -> tuple[int, ...]:
        return tuple(int(x) for x in re.findall(r"\d+", v.split("+")[0])[:3])

    for req in project["dependencies"] + project["optional-dependencies"]["test"]:
        m = re.match(r"([A-Za-z0-9._-]+)(?:\[[^\]]*\])?>=([0-9.]+)", req)
        if m:
            name = re.sub(r"[-_.]+", "-", m.group(1)).lower()
            assert as_tuple(pins[name]) >= as_tuple(m.group(2)), f"{name} {pins[name]} < {m.group(2)}"
