"""paper A's switching-time search on the rig (``servo_cli.papers.gorczyca.analyses.rig``)
against its definition: the grid t1 is the one of the smallest |error| at T."""

from types import MappingProxyType

from servo_cli.kinds.context import AnalysisContext
from servo_cli.papers.gorczyca.analyses.rig import switching_time_search
from servo_cli.spec.loading import load, spec_path


def test_the_searched_t1_is_the_grid_value_nearest_the_zero_of_the_error():
    # the error at T changes sign once in the bracket and is close to linear in t1 there: the
    # grid value of the smallest |error| lies within one sample of the interpolated zero (the
    # most negative error sits at an end of the bracket, 0.1 s away)
    spec = load(spec_path("exp3"))
    a = next(a for a in spec.analyses if a.kind == "switching_time_search")
    ctx = AnalysisContext(
        spec=spec,
        params=MappingProxyType(spec.params_of("A")),
        trajectories=MappingProxyType({}),
        metrics=MappingProxyType({}),
    )
    m = switching_time_search(a, ctx).metrics
    t1, zero = m[f"search.{a.run}.t1"], m[f"search.{a.run}.t1_interpolated"]
    assert a.bracket[0] + spec.ts < zero < a.bracket[1] - spec.ts
    assert abs(t1 - zero) <= spec.ts
