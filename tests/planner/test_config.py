import dataclasses

import pytest
import qpsolvers

from planner import ControllerConfig, PlannerError


def test_defaults_valid_and_frozen() -> None:
    cfg = ControllerConfig()
    assert cfg.solver == "daqp"
    assert cfg.dt_s == pytest.approx(1.0 / cfg.control_rate_hz)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.standoff_m = 0.2  # type: ignore[misc]


def test_keyword_only() -> None:
    with pytest.raises(TypeError):
        ControllerConfig("daqp")  # type: ignore[misc]


def test_unknown_solver_lists_available() -> None:
    with pytest.raises(PlannerError) as err:
        ControllerConfig(solver="nope")
    assert "solver" in str(err.value)
    assert qpsolvers.available_solvers[0] in str(err.value)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_tcp_speed_m_s", -1.0),
        ("collision_min_distance_m", float("nan")),
        ("standoff_m", 5.0),
        ("control_rate_hz", 0.0),
        ("release_wait_timeout_s", 0.0),
        ("use_hand_sphere", 1),
    ],
)
def test_bad_values_name_the_field(field: str, value: object) -> None:
    with pytest.raises(PlannerError, match=field):
        ControllerConfig(**{field: value})


def test_cross_field_checks() -> None:
    with pytest.raises(PlannerError, match="near_human_tcp_speed_m_s"):
        ControllerConfig(max_tcp_speed_m_s=0.1, near_human_tcp_speed_m_s=0.2)
    with pytest.raises(PlannerError, match="speed_near_separation_m"):
        ControllerConfig(speed_near_separation_m=0.5)
    with pytest.raises(PlannerError, match="hold_position_m"):
        ControllerConfig(hold_position_m=(0.0, 1.0))  # type: ignore[arg-type]


def test_replace_validates() -> None:
    cfg = ControllerConfig().replace(standoff_m=0.12)
    assert cfg.standoff_m == 0.12
    with pytest.raises(PlannerError):
        cfg.replace(standoff_m=-1.0)
    assert isinstance(PlannerError("x"), ValueError)
