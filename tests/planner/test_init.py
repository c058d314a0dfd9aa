import planner


def test_every_exported_name_resolves() -> None:
    for name in planner.__all__:
        assert getattr(planner, name) is not None, name
    assert len(set(planner.__all__)) == len(planner.__all__)
