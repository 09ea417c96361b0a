"""The examples run as functions and do what their docstrings say."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_custom_exudyn_pad_pushes_the_fingertip_up(run_cache):
    result = load("custom_exudyn").run(stiffness=200.0, show=False)
    free = run_cache("fig6-passive")
    assert result.stop_reason == "stop_angle"
    # the pad resists the downward (palmar) motion of the tip: the MCP flexes less than without it
    assert result.change_deg()["MCP"] < free.change_deg()["MCP"] - 10.0
    t = min(result.t_stop, free.t_stop)
    assert result.at("tip_y", t) > free.at("tip_y", t)
    assert "model" in result.meta and result.meta["model"].mbs is not None
