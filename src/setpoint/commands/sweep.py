"""setpoint sweep MODEL: a parametric study (one at a time or a grid) or Monte Carlo."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import re
import sys
import time
from dataclasses import dataclass

from .. import ranges
from ..errors import SetpointError
from .._files import interrupts_deferred
from . import _plancache as plancache
from . import _simcli as cli


_MODES = ("one-at-a-time", "grid")


def add_arguments(p) -> None:
    cli.add_common(p)
    p.add_argument("--vary", action="append", default=[], metavar="NAME=v1,v2,...",
                   type=cli.values_type("--vary"),
                   help="values of a parameter or constant input (repeatable; "
                        "default: the model's [study])")
    p.add_argument("--mode", choices=_MODES,
                   help="vary one name at a time, the others nominal, or every combination")
    p.add_argument("--samples", type=cli.number_type(ranges.SAMPLES), metavar="N",
                   help="Monte Carlo: number of samples")
    p.add_argument("--perturb", action="append", default=[], metavar="NAME=FRACTION",
                   type=cli.fraction_type("--perturb"),
                   help="Monte Carlo: perturb NAME by ±FRACTION of its nominal value")
    p.add_argument("--seed", type=cli.number_type(ranges.SEED), default=0, help="Monte Carlo random seed (default 0)")
    p.add_argument("--distribution", choices=["uniform", "normal"], default="uniform",
                   help="uniform in ±FRACTION (default) or normal with σ = FRACTION")
    p.add_argument("--threads", type=cli.number_type(ranges.THREADS), metavar="N",
                   help="threads (default: every core)")
    p.add_argument("--dask", metavar="ADDRESS", type=_address,
                   help="run on an existing Dask cluster (its scheduler's address)")
    p.add_argument("--dask-timeout", metavar="SECONDS", type=cli.number_type(ranges.DASK_TIMEOUT),
                   default=60.0, help="with --dask: give up after this long without a worker, "
                                      "keeping the runs that finished (default 60)")
    p.add_argument("--json", action="store_true",
                   help="print the runs as JSON (schema setpoint.sweep/1)")
    p.add_argument("--out", metavar="FILE", type=cli.path_type("--out", "runs.csv"),
                   help="also write the runs as a table, one row a run: CSV, or Parquet "
                        "for a .parquet name (needs pyarrow)")
    p.add_argument("--plot", metavar="FILE", type=cli.path_type("--plot", "sweep.svg"),
                   help="overlaid figures (one per varied name: FILE-NAME.svg; PNG by suffix)")


def _address(text: str) -> str:
    from ..sim.distributed import check_address
    try:
        return check_address(text)
    except cli.ModelError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


@dataclass(frozen=True)
class _Setup:
    """Everything a sweep derives from the model file, the controller and the
    options that shape the plan: kept on disk (commands._plancache), so a second
    sweep of the same model runs without SymPy."""
    plan: object                        # setpoint.sim.plan.BatchPlan
    parameter_names: tuple[str, ...]
    base: dict                          # --parameter values
    nominal: dict                       # parameters, unknowns (and constant inputs)
    tolerances: tuple                   # the model's [simulation] rtol, atol (or None)
    points: int | None
    t_final: float                      # the default horizon
    reference: float | None             # closed loop: the default step
    output: str | None
    ybar: float
    requirements: dict | None
    study: list | None                  # [[name, [values]], ...] from [study]
    study_mode: str | None
    time_unit: str = "s"
    control: str | None = None          # closed loop: the plant input, for "settled"
    ubar: float = 0.0

    def to_json(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "plan"}
        return {**d, "plan": self.plan.to_json()}

    @classmethod
    def from_json(cls, d) -> "_Setup":
        """A stored setup, every field checked (CacheError if one is wrong)."""
        from .. import _stored as st
        from ..sim.plan import BatchPlan
        d = st.fields(d, cls.__dataclass_fields__, "the sweep")
        num, opt = st.number, st.optional
        study = None if d["study"] is None else st.items(d["study"], None, "study")
        return cls(BatchPlan.from_json(d["plan"]), st.texts(d["parameter_names"], "names"),
                   st.named_numbers(d["base"], "base"), st.named_numbers(d["nominal"], "nominal"),
                   tuple(opt(num, v, "tolerances") for v in st.items(d["tolerances"], 2,
                                                                     "tolerances")),
                   opt(st.count, d["points"], "points"), num(d["t_final"], "t_final"),
                   opt(num, d["reference"], "reference"), opt(st.text, d["output"], "output"),
                   num(d["ybar"], "ybar"), _stored_requirements(d["requirements"]),
                   None if study is None else [
                       [st.text(k, "study"), list(st.numbers(v, "study"))]
                       for k, v in (st.items(e, 2, "study") for e in study)],
                   opt(st.choice, d["study_mode"], _MODES, "mode"), st.text(d["time_unit"], "unit"),
                   opt(st.text, d["control"], "control"), num(d["ubar"], "ubar"))

    def requirements_record(self):
        from ..specs import Requirements
        return None if self.requirements is None else Requirements(**self.requirements)


def _stored_requirements(d) -> dict | None:
    """The stored [requirements]: each field of its declared type (CacheError if not)."""
    from .. import _stored as st
    from ..specs import Requirements
    if d is None:
        return None
    st.fields(d, (), "requirements")
    checks = {f.name: (st.text if "str" in f.type else st.number)
              for f in dataclasses.fields(Requirements)}
    if set(d) - set(checks):
        raise st.bad("requirements has unknown fields")
    return {k: st.optional(checks[k], v, f"requirements.{k}") for k, v in d.items()}


def _cache_key(args) -> str | None:
    from ..sim.build import backend_is_compiled
    if args.dask or not backend_is_compiled():
        return None
    options = {"closed_loop": args.closed_loop, "parameter": args.parameter}
    if not args.closed_loop:
        options.update(input=args.input, initial=args.initial)
    return plancache.key("sweep", [args.model, args.controller], options)


def _build_setup(model, args) -> _Setup:
    from .. import workflow
    from ..sim import api
    sim = model.sections.simulation
    base = cli.parse_parameters(model, args.parameter)
    pv = api.parameter_values(model)
    closed = args.closed_loop
    req = model.sections.requirements
    output, ybar, reference, control, ubar = None, 0.0, None, None, 0.0
    K = cli.load_controller(model, args.controller) if closed else None
    plan, nominal, op = workflow.sweep_plan(
        model, closed_loop=closed, controller=K, parameters=base,
        inputs=None if closed else cli.parse_inputs(model, args.input),
        initial=None if closed else cli.parse_initial(model, args.initial))
    if closed:
        reference = req.reference if req else 1.0
        output, ybar, control, ubar = workflow.step_signals(model, op, K)
        horizon = workflow.closed_loop_horizon(model)
    else:
        horizon = sim.t_final or 10.0
    study = model.sections.study
    return _Setup(plan, tuple(sorted(pv.names)), base, nominal, (sim.rtol, sim.atol),
                  sim.points, horizon, reference, output, ybar,
                  None if req is None else dataclasses.asdict(req),
                  [[k, list(v)] for k, v in study.vary] if study and study.vary else None,
                  study.mode if study else None, model.time_unit or "s", control, ubar)


class _Model:
    """The model, loaded only when something needs it (a cache miss, --plot, an
    expression in --vary)."""

    def __init__(self, path: str, model=None):
        self.path, self._model = path, model

    def __call__(self):
        if self._model is None:
            import setpoint
            self._model = setpoint.load_model(self.path)
        return self._model


def _setup(args) -> tuple[_Setup, _Model, str | None]:
    """The setup from the cache, or built from the model (then also the key to
    store it under, once its library exists)."""
    key = _cache_key(args)
    doc = plancache.load(key)
    if doc is not None:
        try:
            setup = _Setup.from_json(doc)
            setup.plan.load()           # the library checked (CacheError if gone, damaged)
            return setup, _Model(args.model), None
        except (ValueError, OSError):   # a damaged entry (CacheError is an OSError): rebuild
            pass
    cli.compile_ahead()
    model = _Model(args.model)
    m = model()
    # a misspelt name fails before the derivation and the compiler run
    _check_names(args, {p.name for p, _ in m.parameters} | {u.name for u in m.unknowns}
                 | (set() if args.closed_loop else set(m.input_names)), m.name,
                 tuple(sorted(p.name for p, _ in m.parameters)))
    return _build_setup(m, args), model, key


def _check_names(args, allowed: set[str], model_name: str, parameters, vary=None) -> None:
    """Every --perturb and --vary name (or the [study]'s) is one a run can set."""
    for item in args.perturb:
        name = cli.split_assignment(item, "--perturb")[0]
        if name not in allowed:
            raise cli.ModelError(f"--perturb {name}: not a parameter of {model_name}",
                                 hint="parameters: " + ", ".join(parameters))
    names = list(vary) if vary is not None else [
        cli.split_assignment(item, "--vary")[0] for item in args.vary]
    for name in names:
        if name not in allowed:
            raise cli.ModelError(f"--vary {name}: not a parameter"
                                 + ("" if args.closed_loop else " or constant input")
                                 + f" of {model_name}",
                                 hint="names you can vary: " + ", ".join(sorted(allowed)))


def _vary(setup: _Setup, model: _Model, args) -> tuple[dict[str, list[float]], str]:
    if args.vary:
        vary = {}
        for item in args.vary:
            name, text = cli.split_assignment(item, "--vary")
            vals = [_vary_value(model, name, v.strip()) for v in text.split(",") if v.strip()]
            if not vals:
                raise cli.ModelError(f"--vary {name}: no values", hint="e.g. --vary M=800,1000")
            vary[name] = vals
        return vary, args.mode or "one-at-a-time"
    if not setup.study:
        raise cli.ModelError(f"{setup.plan.model_name} has no [study] section",
                             hint="give --vary NAME=v1,v2,... or --samples N --perturb NAME=F")
    return {k: list(v) for k, v in setup.study}, args.mode or setup.study_mode


def _vary_value(model: _Model, name: str, text: str) -> float:
    """A --vary value: a plain number without loading the model, else an expression."""
    if not _NUMBER.fullmatch(text):
        return cli.parse_number(model(), name, text, "--vary")
    v = float(text)
    if not math.isfinite(v):
        raise cli.ModelError(f"--vary {name}={text}: not a finite number (it is {v})",
                             symbol=name, hint=f"e.g. --vary {name}=800,1000,1200")
    return v


def _plot_paths(plot: str, mode: str, names) -> list:
    """The figures of --plot FILE: one per varied name (one at a time), else FILE."""
    from pathlib import Path

    from ..plots.style import numbered
    return [numbered(plot, n) for n in names] if mode == "one-at-a-time" else [Path(plot)]


def _check_outputs(args, mode: str | None, names) -> None:
    """--out and every --plot figure, before the first run (mode None: not yet known)."""
    from .._files import check_outputs
    paths = [args.out] if args.out else []
    if args.plot and mode is not None:
        paths += _plot_paths(args.plot, mode, names)
    elif args.plot:
        paths.append(args.plot)          # at least its directory, before the setup
    check_outputs(paths, args.force)


def _runs(setup: _Setup, model: _Model, args):
    """The study's runs (a Monte Carlo's drawn as they are run), its mode and the
    values varied."""
    from ..sim import study
    nominal, plan = setup.nominal, setup.plan
    if args.samples is not None or args.perturb:
        if not args.samples or not args.perturb:
            raise cli.ModelError("Monte Carlo needs both --samples N and --perturb NAME=FRACTION",
                                 hint="e.g. --samples 100 --perturb M=0.1 (±10 % of M)")
        _check_names(args, set(nominal), plan.model_name, setup.parameter_names)
        runs = study.monte_carlo(nominal, _perturbations(args), args.samples, args.seed,
                                 args.distribution)
        return runs, "monte-carlo", {}
    vary, mode = _vary(setup, model, args)
    _check_names(args, set(nominal), plan.model_name, setup.parameter_names, vary)
    runs = study.one_at_a_time(vary) if mode == "one-at-a-time" else study.grid(vary)
    return runs, mode, vary


def run(args) -> int:
    from ..progress import Progress
    from ..sim import collect, study
    from ..sim.core import Options
    from ..sim.plan import grid

    t_start = time.perf_counter()
    cli.check_loop_options(args)
    monte_carlo = args.samples is not None or bool(args.perturb)
    # the outputs known from the options alone, before the setup compiles anything
    _check_outputs(args, "monte-carlo" if monte_carlo else
                   (args.mode or "one-at-a-time") if args.vary else None,
                   [cli.split_assignment(v, "--vary")[0] for v in args.vary])
    setup, model, store_as = _setup(args)
    t_ready = time.perf_counter()
    plan = setup.plan
    rtol, atol = cli.tolerances(args, defaults=setup.tolerances)
    points = args.points or setup.points or 1001
    closed = args.closed_loop
    runs, mode, vary = _runs(setup, model, args)
    _check_outputs(args, mode, list(vary))          # every figure, before the first run
    reference = None
    if closed:
        reference = args.reference if args.reference is not None else setup.reference
    t = grid(args.t_final or setup.t_final, None, points)
    report = study.Report(closed, setup.output, setup.ybar, reference,
                          setup.requirements_record(), setup.control, setup.ubar)
    # what the chunks keep for --plot (nothing without it)
    keep = (collect.figure_keep(plan.layout, setup.output, closed, mode, len(runs))
            if args.plot else study.Keep())
    bar = Progress(f"sweep {len(runs)} runs")
    stream = collect.open_stream(plan, runs, setup.base, t, Options(rtol=rtol, atol=atol),
                                 report, keep, threads=args.threads, dask=args.dask,
                                 dask_timeout=args.dask_timeout, progress=bar)
    head = {"schema": "setpoint.sweep/1", "model": plan.model_name,
            "time_unit": setup.time_unit, "mode": mode, "closed_loop": closed}
    with contextlib.ExitStack() as files:
        table = None
        if args.out:
            from ..runtable import RunTable
            lay = plan.layout
            table = files.enter_context(RunTable(
                args.out, list(vary) if vary else list(runs.names),
                lay.state_names[:lay.n_plant], closed, force=args.force))
        collected = _stream(stream, study.Collector(keep, t), head, args.json, bar, table)
    if not args.dask and store_as is not None and plan.library:
        plancache.save(store_as, setup.to_json())
    doc = collect.tail(stream, collected, len(runs), t_start, t_ready, closed, reference)
    if args.json:
        with interrupts_deferred():
            collected.document.close(doc)
    else:
        _summary({**head, **doc}, collected.first, setup.time_unit)
    if args.plot and collected.kept:
        _plots(model(), args, mode, vary, collected, setup.nominal, closed, setup.output,
               setup.ybar, reference, report.requirements, len(runs))
    if collected.failed:
        cli.note(f"setpoint sweep: {collected.failed} of {collected.finished} runs failed")
    if collected.retried:
        cli.note(f"setpoint sweep: {collected.retried} chunk(s) resubmitted after a worker "
                 "was lost")
    stopped = stream.stats.get("stopped")
    if stopped is not None:         # the cluster lost its workers: what finished is out
        raise SetpointError(f"the sweep stopped: {stopped}; {collected.finished} of {len(runs)} "
                            "runs had finished" + ("; they are in the output" if args.json or
                                                   args.out or args.plot else ""), hint="start workers (`dask worker ADDRESS`) and run it again, or "
                           "raise --dask-timeout")
    if doc["interrupted"]:
        cli.note(f"setpoint sweep: interrupted; kept the {collected.finished} finished runs")
        return 130
    return 0


def _stream(stream, collected, head: dict, as_json: bool, bar, table=None):
    """The study collected (sim.collect), with --json each run's entry written as
    its chunk arrives (the document is never whole in memory), with --out its rows."""
    from ..jsonstream import StreamedDocument
    from ..sim.collect import collect
    document = collected.document = (StreamedDocument(sys.stdout, head, "runs") if as_json
                                     else None)

    def write(res) -> None:
        with interrupts_deferred():     # never half an entry on stdout
            document.entries(res.docs())
    consumers = ([table.add] if table is not None else []) + ([write] if as_json else [])
    try:
        collect(stream, collected, consumers)
    except BaseException as exc:
        if collected.document is not None:
            # the document stays valid JSON: what ran, and why the rest did not
            with interrupts_deferred():
                collected.document.close({"finished": collected.finished, "interrupted": True,
                                          "error": str(exc)})
        raise
    finally:
        bar.close()
    return collected


def _summary(doc, docs, unit: str) -> None:
    w = sys.stdout.write
    w(f"{doc['model']}: {doc['mode']}, {doc['finished']} runs, {doc['failed']} failed, "
      f"batch {doc['elapsed_s']:.3f} s ({doc['backend']})\n")
    for d in docs[:40]:
        pars = ", ".join(f"{k}={v:.4g}" for k, v in d["parameters"].items())
        if not d["ok"]:
            w(f"  {pars}: FAILED at t = {d['failed_at']:.4g}: {d['message']}\n")
        elif "settling_time" in d:
            ts = d["settling_time"]
            w(f"  {pars}: settling {ts if ts is None else round(ts, 3)} {unit}, overshoot "
              f"{d['overshoot'] if d['overshoot'] is None else round(100 * d['overshoot'], 2)} %"
              f", {'meets' if d['meets'] else 'fails'}\n")
        else:
            w(f"  {pars}: ok, final " + ", ".join(f"{k}={v:.4g}" for k, v in d["final"].items())
              + "\n")
    if len(docs) > 40:
        w(f"  ... {len(docs) - 40} more (use --json)\n")
    if doc.get("closed_loop"):
        w(f"meet the requirements: {doc['meets']} of {doc['finished']}\n")


def _plots(model, args, mode, vary, collected, nominal, closed, out_name, ybar, reference, req,
           total: int) -> None:
    from ..plots.style import save
    from ..plots.timeseries import plot_overlay
    from ..sim import api

    pv = api.parameter_values(model)
    target = (ybar, reference, req.settling_band if req else 0.02) if closed else None
    show = None
    if closed:
        show = tuple(model.state_names) + (out_name,) + tuple(model.input_names)

    def values_of(r):
        return {**pv({k: v for k, v in r.parameters.items() if k in pv.names})}

    finished = collected.kept
    loop = "closed loop" if closed else "open loop"
    if mode == "one-at-a-time":
        for name, path in zip(vary, _plot_paths(args.plot, mode, vary)):
            group = [(r, tr) for r, tr in finished if r.group == name]
            if not group:
                continue
            fig = plot_overlay(model, [tr for _, tr in group], [r.label for r, _ in group],
                               title=f"{model.name} ({loop}): varying {name}, others nominal",
                               values=[values_of(r) for r, _ in group], legend_title=name,
                               show=show, target=target)
            cli.note(f"wrote {save(fig, path, force=args.force)}")
    else:
        title = (f"{model.name} ({loop}): Monte Carlo, " + ", ".join(
            f"{k} ±{v:g}" for k, v in _perturbations(args).items())) if mode == "monte-carlo" \
            else f"{model.name} ({loop}): grid over " + ", ".join(vary)
        bands = collected.bands.summary() if collected.bands is not None else None
        fig = plot_overlay(model, [tr for _, tr in finished], [r.label for r, _ in finished],
                           title=title, values=[values_of(r) for r, _ in finished],
                           show=show, target=target, bands=bands,
                           runs_in_study=(collected.finished, collected.failed))
        cli.note(f"wrote {save(fig, args.plot, force=args.force)}")


def _perturbations(args) -> dict[str, float]:
    return {k: float(v) for k, v in (cli.split_assignment(i, "--perturb") for i in args.perturb)}
