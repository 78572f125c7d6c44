"""--vary and make_plan: the values a field takes, each impossible sweep refused in one line,
the points a plan makes and their order."""

import pandas as pd
import pytest

from servo_cli.errors import SpecError
from servo_cli.record.sweeps import MAX_POINTS, Vary, make_plan, run_batch
from servo_cli.spec.loading import read, spec_path

EXP4 = spec_path("exp4")


def test_vary_parses_a_linear_range_and_rejects_nonsense():
    assert Vary.parse("rig.dead_zone=0:0.04:3").values == (0.0, 0.02, 0.04)
    assert Vary.parse("rig.encoder_counts=0:2000:5").values == (0, 500, 1000, 1500, 2000)
    log = Vary.parse("rig.tach_noise=0.0001:0.01:3:log").values
    assert log == pytest.approx((1e-4, 1e-3, 1e-2), rel=1e-14)
    assert log[0] == 1e-4 and log[-1] == 1e-2  # the ends exact, on every CPU (portable)
    assert Vary.parse("runs.optimal.plant=rig,nonlinear").values == ("rig", "nonlinear")
    assert Vary.parse("rig.encoder_counts=500,1000").values == (500, 1000)
    with pytest.raises(SpecError, match="a log range needs start and stop > 0"):
        Vary.parse("rig.tach_noise=0:0.01:3:log")
    with pytest.raises(SpecError, match=r"expected key\.path=start:stop:count"):
        Vary.parse("rig.dead_zone=0:0.04:3:lin")
    with pytest.raises(SpecError, match=r"expected key\.path=start:stop:count"):
        Vary.parse("rig.dead_zone=0:0.04")
    with pytest.raises(SpecError, match=r"--vary rig\.dead_zome=0: unknown key"):
        make_plan(read(EXP4), str(EXP4), [], ["rig.dead_zome=0:1:2"], 1, 1)
    with pytest.raises(SpecError, match=r"--vary rig\.dead_zone=1: Input should be less than 1"):
        make_plan(read(EXP4), str(EXP4), [], ["rig.dead_zone=0:2:3"], 1, 1)


@pytest.mark.parametrize(
    "item",
    [
        "rig.dead_zone",
        "=0:0.04:3",
        "rig.dead_zone=",
        "rig.dead_zone=0:0.04:0",
        "rig.dead_zone=0:inf:3",
        "rig.dead_zone=nan:0.04:3",
    ],
)
def test_vary_names_the_form_it_expects_for_a_malformed_item(item):
    # no '=', no key, no range, no values, an end that is not finite: one line quoting the item
    with pytest.raises(SpecError) as exc:
        Vary.parse(item)
    assert str(exc.value) == (
        f"--vary {item!r}: expected key.path=start:stop:count[:log] or key.path=v1,v2,..."
    )


def test_vary_splits_at_the_first_equals_sign_and_keeps_whole_numbers_only_when_all_are():
    assert Vary.parse("runs.optimal.plant=a=b") == Vary(path="runs.optimal.plant", values=("a=b",))
    values = Vary.parse("rig.dead_zone=0:1:3").values
    assert values == (0.0, 0.5, 1.0) and all(isinstance(v, float) for v in values)
    assert all(isinstance(v, float) for v in Vary.parse("rig.dead_zone=0.0:2:3").values)
    with pytest.raises(SpecError, match="a log range needs start and stop > 0"):
        Vary.parse("rig.tach_noise=0.001:0:3:log")


def test_a_range_may_have_as_many_values_as_a_sweep_may_have_points_and_no_more():
    assert len(Vary.parse(f"rig.dead_zone=0:0.04:{MAX_POINTS}").values) == MAX_POINTS
    with pytest.raises(SpecError, match=f"{MAX_POINTS + 1:,} values, over the {MAX_POINTS:,}"):
        Vary.parse(f"rig.dead_zone=0:0.04:{MAX_POINTS + 1}")


def test_make_plan_refuses_each_impossible_sweep_in_one_line():
    data, source, one = read(EXP4), str(EXP4), ["rig.dead_zone=0.01"]
    for seeds, batch in ((0, 1), (1, 0)):
        with pytest.raises(SpecError, match=r"^--seeds and --batch-size must be at least 1$"):
            make_plan(data, source, [], one, seeds, batch)
    with pytest.raises(SpecError, match=r"^a sweep needs at least one --vary key\.path="):
        make_plan(data, source, [], [], 1, 1)
    twice = ["rig.encoder_counts=500", "rig.dead_zone=0:0.02:2", "rig.dead_zone=0.01"]
    with pytest.raises(SpecError, match=r"^--vary rig\.dead_zone: given twice"):
        make_plan(data, source, [], twice, 1, 1)
    make_plan(data, source, [], one, MAX_POINTS, 1)  # grid x seeds at the limit: accepted
    with pytest.raises(SpecError, match=f"over {MAX_POINTS:,}$"):
        make_plan(data, source, [], one, MAX_POINTS + 1, 1)
    with pytest.raises(SpecError, match="one point of a swept run holds 601 samples"):
        make_plan(data, source, [], one, 1, 1, max_samples=100)
    with pytest.raises(SpecError, match=f"^{source}: no run named 'nope' to sweep$"):
        make_plan(data, source, [], one, 1, 1, ["nope"])
    with pytest.raises(SpecError, match=f"^{source}: seed: "):  # an error of the file itself
        make_plan(data | {"seed": "x"}, source, [], one, 1, 1)


def test_every_point_carries_the_fixed_overrides_and_takes_one_value_per_field():
    plan = make_plan(
        read(EXP4), str(EXP4), ["rig.encoder_counts=500"], ["rig.dead_zone=0:0.02:2"], 1, 1
    )
    assert plan.spec_of((0.02,)).rig.encoder_counts == 500
    assert plan.spec_of((0.02,)).rig.dead_zone == 0.02
    with pytest.raises(ValueError, match="zip"):
        plan.spec_of((0.0, 0.02))


def test_points_are_numbered_across_batches_and_rows_come_in_order_with_a_fresh_index():
    # two runs per point: rows are made run by run and sorted by point, then renumbered
    plan = make_plan(
        read(EXP4),
        str(EXP4),
        ["t_final=2.5"],
        ["rig.dead_zone=0:0.02:2"],
        2,
        2,
        ["optimal", "suboptimal"],
    )
    for batch in (0, 1):
        rows = run_batch(plan, batch)
        assert rows["point"].tolist() == [2 * batch] * 2 + [2 * batch + 1] * 2
        assert rows["run"].tolist() == ["optimal", "suboptimal"] * 2
        assert rows.index.equals(pd.RangeIndex(4))
