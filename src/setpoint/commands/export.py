"""``setpoint export MODEL --c DIR``: the controller as C99 for the target
(setpoint_controller.h and setpoint_controller.c; docs/c-controller.md)."""

from __future__ import annotations


def add_arguments(p) -> None:
    from .. import ranges
    from ..hardware import DISCRETIZATIONS
    from ._simcli import number_type, path_type
    p.add_argument("--c", required=True, metavar="DIR", dest="c_dir",
                   type=path_type("--c", "firmware/control"),
                   help="directory for setpoint_controller.h and setpoint_controller.c "
                        "(created if missing)")
    p.add_argument("--controller", metavar="FILE|C(s)",
                   help="export this controller (the JSON of `setpoint design --json`, or a "
                        "transfer function in s) instead of the model's [controller] or a "
                        "designed one")
    p.add_argument("--sample-time", metavar="Ts", type=number_type(ranges.SAMPLE_TIME),
                   help="discretize at this sample time (the model's time unit; default: "
                        "[controller] sample_time)")
    p.add_argument("--method", choices=list(DISCRETIZATIONS),
                   help="discretization of a continuous controller (default: the model's, "
                        "else tustin)")
    p.add_argument("--anti-windup", choices=["auto", "none", "conditional"], default="auto",
                   help="auto (default): a controller with integral action whose command "
                        "saturates gets the anti-windup the design chooses (back-calculation "
                        "when it can, else conditional integration); conditional: hold the "
                        "controller state while a command is past a limit and the update "
                        "would push it further")
    p.add_argument("--force", action="store_true",
                   help="overwrite setpoint_controller.h/.c in DIR")


def run(args) -> int:
    from ..export import export_c
    from ..modelfile import load_model
    from ..sim.sampled import AntiWindup
    from ._simcli import load_controller
    model = load_model(args.model)
    given = load_controller(model, args.controller) if args.controller else None
    aw = AntiWindup("conditional") if args.anti_windup == "conditional" else args.anti_windup
    paths = export_c(model, args.c_dir, controller=given, sample_time=args.sample_time,
                     method=args.method, anti_windup=aw, force=args.force)
    print(f"setpoint export: wrote {', '.join(str(p) for p in paths)}")
    return 0
