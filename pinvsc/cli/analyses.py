"""``pinvsc robustness`` and ``pinvsc pareto``: :mod:`pinvsc.robustness` and :mod:`pinvsc.pareto` from the command line."""

from __future__ import annotations


from pinvsc.cli.setup import controller_from_file
from pinvsc.errors import ScenarioError


def _value_or_range(values: list[float], flag: str):
    if len(values) not in (1, 2):
        raise ScenarioError(f"{flag} takes a value or LO HI, got {len(values)} numbers")
    return values[0] if len(values) == 1 else tuple(values)


def perturbations(args):
    from pinvsc.analyses.monte_carlo import Perturbations

    kg = None if args.payload_kg is None else _value_or_range(args.payload_kg, "--payload-kg")
    return Perturbations(payload=_value_or_range(args.payload, "--payload"), payload_mass=args.payload_mass,
                         payload_kg=kg,
                         payload_frame=args.payload_frame, link_mass=args.link_mass, friction=args.friction,
                         motor=args.motor, counts_per_rev=tuple(args.counts) if args.counts else (None,),
                         noise_std=_value_or_range(args.noise, "--noise"),
                         sample_period=_value_or_range(args.period, "--period"))


def cmd_robustness(args) -> int:
    from pinvsc.cli.setup import check_output_dir, executor_for, scenario_from_args, switches_of
    from pinvsc.io import check_output_files, save_figure, write_json
    from pinvsc.analyses.monte_carlo import robustness

    names = ["robustness.json", "robustness.png"]
    out = check_output_files(check_output_dir(args.out), names)
    s = scenario_from_args(args)
    s.refuse_outputs([out / n for n in names])
    controllers = {}
    for sw in switches_of(s, args.switch):
        ctl = s.controller if sw is None else s.controller.replace(switch=sw)
        controllers[sw or type(ctl).__name__.lower()] = ctl
    for path in args.controller:
        name, ctl = controller_from_file(path, s.arm, plugins=s.plugins)
        controllers[name] = ctl
    with executor_for(args.dask) as ex:
        rob = robustness(s.arm, s.ref, controllers, perturbations(args), n=args.samples, seed=args.seed,
                         executor=ex, progress=not args.quiet, **s.run)
    for name, summary in rob.summary.items():
        q = summary["ew_max_mm_p5_p50_p95"]
        spread = f"e_wmax p5/p50/p95 {q[0]:.3f}/{q[1]:.3f}/{q[2]:.3f} mm" if q else "some runs diverged"
        print(f"{name:>8}: {summary['share_meeting_demand']:.0%} of {len(rob.samples)} plants within "
              f"{rob.demand_mm:g} mm; {spread}; worst {summary['worst']['ew_max_mm']:.3f} mm "
              f"(plant {summary['worst']['index']})")
    write_json(out / "robustness.json", rob.to_json())
    save_figure(rob.plot(), out / "robustness.png")
    print(f"wrote robustness.json and robustness.png in {out}/ ({rob.wall_time:.1f} s)")
    return 0


def cmd_pareto(args) -> int:
    from pinvsc.cli.setup import check_output_dir, scenario_from_args
    from pinvsc.io import check_output_files, save_figure, write_json
    from pinvsc.analyses.tradeoff import pareto

    names = ["pareto.json", "pareto.png"]
    out = check_output_files(check_output_dir(args.out), names)
    s = scenario_from_args(args)
    s.refuse_outputs([out / n for n in names])
    marks = {"scenario gains" if not s.paper else "non-optimal (paper)": s.controller}
    for path in args.controller:
        name, ctl = controller_from_file(path, s.arm, plugins=s.plugins)
        marks[name] = ctl
    bounds = s.scenario.optimize.kwargs.get("bounds")
    front = pareto(s.arm, s.ref, controller=s.controller, bounds=bounds, budgets=args.budgets, grid=args.grid,
                   maxiter=args.maxiter, marks=marks, progress=not args.quiet, **s.run)
    for p in front.front_points():
        gains = ", ".join(f"{k} = {v:.4g}" for k, v in p["x"].items())
        print(f"  E = {p['energy_J']:9.4f} J   e_wmax = {p['ew_max_mm']:.4f} mm   {gains}   ({p['source']})")
    for name, p in front.marks.items():
        where = "on the front" if p in front.front_points() else "dominated by the front"
        print(f"{name}: E = {p['energy_J']:.4f} J, e_wmax = {p['ew_max_mm']:.4f} mm ({where})")
    write_json(out / "pareto.json", front.to_json())
    save_figure(front.plot(), out / "pareto.png")
    print(f"wrote pareto.json and pareto.png in {out}/ ({len(front.points)} candidates, {front.wall_time:.1f} s)")
    return 0
