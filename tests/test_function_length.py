"""Long functions stay rare: at most two over 80 lines outside the numerical kernels of
``vision/`` and ``kinematics/`` (the solvers and detectors, one algorithm each)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "seeprobe"
MAX_LINES = 80
MAX_LONG = 2
#: (module, function): the numerical kernels that may be longer
KERNELS = {
    ("vision/aruco_map.py", "refine_markers"),
    ("vision/target_pose.py", "pose_from_corners"),
    ("vision/cbdetect.py", "refine_corners_subpixel"),
    ("vision/cbdetect.py", "detect_checkerboard"),
    ("kinematics/camera_refine.py", "refine_camera"),
    ("kinematics/identification.py", "identify"),
}


def long_functions(package: Path = PACKAGE) -> list[tuple[str, str, int]]:
    """``(module, function, lines)`` of every function longer than :data:`MAX_LINES`."""
    out = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_LINES:
                    out.append((path.relative_to(package).as_posix(), node.name, n))
    return out


def test_at_most_two_long_functions_outside_the_kernels():
    outside = [f for f in long_functions() if f[:2] not in KERNELS]
    assert len(outside) <= MAX_LONG, outside


def test_kernels_are_numerical_rooms():
    assert all(module.split("/")[0] in ("vision", "kinematics") for module, _ in KERNELS)


def test_the_counter_sees_a_long_function(tmp_path):
    (tmp_path / "x.py").write_text("def f():\n" + "    pass\n" * MAX_LINES)
    assert long_functions(tmp_path) == [("x.py", "f", MAX_LINES + 1)]
