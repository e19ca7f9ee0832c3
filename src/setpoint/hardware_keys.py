"""The model file's hardware keys, read into :mod:`setpoint.hardware` values.

``[controller] sample_time`` / ``discretization`` (or ``method``) /
``computation_delay``, ``[model] delay``, ``[actuator.NAME]`` and ``[sensor.NAME]``.
The loader (:mod:`setpoint.modelfile`) calls :func:`load_hardware` with itself, so
every refusal here names the file, the line, the key and the symbol the same way
as the rest of the format, and suggests the fix.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from . import expr as ex
from .errors import ModelError
from .hardware import DISCRETIZATIONS, Actuator, DeadTime, Hardware, Sampling, Sensor

if TYPE_CHECKING:
    from .modelfile import _Loader

SAMPLING_KEYS = {"sample_time", "discretization", "method", "computation_delay"}
ACTUATOR_KEYS = {"min", "max", "rate", "resolution"}
SENSOR_KEYS = {"resolution"}


def load_hardware(ld: _Loader, inputs: list[str], outputs: list[str]) -> Hardware:
    """The Hardware of the file's data (empty tables: the ideal loop)."""
    d = ld.data
    model = d.get("model") or {}
    controller = d.get("controller") if isinstance(d.get("controller"), dict) else {}
    return _built(ld, lambda: Hardware(
        actuators=_actuators(ld, d.get("actuator"), inputs),
        sensors=_sensors(ld, d.get("sensor"), outputs),
        sampling=_sampling(ld, controller),
        delays=_delays(ld, model.get("delay"), inputs, outputs)), None, None)


def _built(ld: _Loader, make, section: str | None, key: str | None):
    """A hardware value's own refusal (min above max, ...) located in the file."""
    try:
        return make()
    except ModelError as exc:
        raise ld.src.error(exc, None, section, key) from None


def _named(ld: _Loader, name: str, pool: list[str], what: str, section: str,
           key: str | None, example: str) -> None:
    """``name`` must be one of ``pool`` (``what`` they are); the nearest one otherwise."""
    if name in pool:
        return
    guess = ex.suggest(name, pool)
    # a name TOML decoded from an escape is not in the text: the key's line then
    found = key is not None and ld.src.locate(name, section, key)[0] is not None
    raise ld.fail(f"{name!r} is not one of the model's {what}", needle=name if found else None,
                  section=section, key=key, symbol=name,
                  hint=(f"did you mean {guess!r}? " if guess else "")
                  + f"the model's {what}: {', '.join(pool)} ({example})")


# ---------------------------------------------------------------- [controller]
def _sampling(ld: _Loader, c: dict) -> Sampling | None:
    present = SAMPLING_KEYS & set(c)
    if not present:
        return None
    if "discretization" in c and "method" in c:
        raise ld.fail("[controller] gives both discretization and method", section="controller",
                      key="method", symbol="method",
                      hint="they are one key (method is a synonym): keep "
                           "discretization = \"tustin\"")
    if "sample_time" not in c:
        other = sorted(present)[0]
        raise ld.fail(f"[controller] {other} without sample_time", section="controller",
                      key=other, symbol=other,
                      hint="add sample_time = 0.1 (in the model's time unit), or "
                           "sample_time = \"auto\" to let design propose one")
    ts_value = c["sample_time"]
    if ts_value == "auto":
        ts = None
    elif isinstance(ts_value, str):
        raise ld.fail(f"[controller] sample_time must be a number or \"auto\", got "
                      f"{ts_value!r}", section="controller", key="sample_time",
                      symbol="sample_time",
                      hint="a number without quotes, sample_time = 0.1 (time units), or "
                           "sample_time = \"auto\" (lower case) to let design propose one")
    else:
        ts = ld.number(ts_value, "sample_time", "controller", "sample_time", positive=True)
    key = "method" if "method" in c else "discretization"
    method = c.get(key, "tustin")
    if method not in DISCRETIZATIONS:
        guess = ex.suggest(str(method), DISCRETIZATIONS) if isinstance(method, str) else None
        raise ld.fail(f"[controller] {key} {method!r} is not a discretization setpoint knows",
                      section="controller", key=key, symbol=key,
                      hint=(f"did you mean {guess!r}? " if guess else "")
                      + "one of: " + ", ".join(f'"{m}"' for m in DISCRETIZATIONS))
    delay = 0
    if "computation_delay" in c:
        v = c["computation_delay"]
        if isinstance(v, bool) or v not in (0, 1):
            raise ld.fail(f"[controller] computation_delay is 0 or 1 sample, got {v!r}",
                          section="controller", key="computation_delay",
                          symbol="computation_delay",
                          hint="computation_delay = 1 (u[k] applied one sample after "
                               "y[k] is read), or 0")
        delay = int(v)
    return _built(ld, lambda: Sampling(ts, method, delay), "controller", "sample_time")


# ---------------------------------------------------------------- [model] delay
def _delays(ld: _Loader, table: Any, inputs: list[str], outputs: list[str]
            ) -> tuple[DeadTime, ...]:
    if table is None:
        return ()
    if not isinstance(table, dict):
        raise ld.fail("[model] delay must be a table of input or output names to dead times",
                      section="model", key="delay", symbol="delay",
                      hint=f"delay = {{ {inputs[0]} = 0.2 }} (in the model's time unit)")
    out = []
    for name, value in table.items():
        _named(ld, name, inputs + outputs, "inputs and outputs",
               "model", "delay", f"delay = {{ {inputs[0]} = 0.2 }}")
        seconds = ld.number(value, f"delay of {name}", "model", "delay", minimum=0)
        out.append(DeadTime(name, seconds))
    return tuple(out)


# ---------------------------------------------------------------- [actuator.*]
def _per_signal(ld: _Loader, table: Any, kind: str, pool: list[str], allowed: set[str],
                example: str) -> list[tuple[str, str, dict]]:
    """[kind.NAME] tables: (name, section, table) each, names and keys checked."""
    if table is None:
        return []
    if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
        raise ld.fail(f"[{kind}] must hold one table per name: [{kind}.{pool[0]}]",
                      section=kind, symbol=kind, hint=example)
    out = []
    for name, entries in table.items():
        section = f"{kind}.{name}"
        what = "inputs" if kind == "actuator" else "outputs"
        _named(ld, name, pool, what, section, None, example)
        ld.check_keys(entries, allowed, f"[{section}]", section)
        if not entries:
            raise ld.fail(f"[{section}] is empty", section=section, symbol=name, hint=example)
        out.append((name, section, entries))
    return out


def _actuators(ld: _Loader, table: Any, inputs: list[str]) -> tuple[Actuator, ...]:
    out = []
    for name, section, t in _per_signal(ld, table, "actuator", inputs, ACTUATOR_KEYS,
                                        f"[actuator.{inputs[0]}] min = -400, max = 400"):
        kw = {k: ld.number(t[k], k, section, k, positive=k in ("rate", "resolution"))
              for k in ACTUATOR_KEYS & set(t)}
        out.append(_built(ld, lambda: Actuator(name, **kw), section,
                          "min" if "min" in kw else next(iter(sorted(kw)))))
    return tuple(out)


def _sensors(ld: _Loader, table: Any, outputs: list[str]) -> tuple[Sensor, ...]:
    out = []
    for name, section, t in _per_signal(ld, table, "sensor", outputs, SENSOR_KEYS,
                                        f"[sensor.{outputs[0]}] resolution = 0.001"):
        r = ld.number(t["resolution"], "resolution", section, "resolution", positive=True)
        out.append(Sensor(name, r))
    return tuple(out)
