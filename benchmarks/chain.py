"""A chain of N masses joined by springs with a cubic hardening term, the first
tied to a wall, a force F on the last: the scale model of issue 15 (2N states).

    m·x_i'' = −k·(x_i − x_{i−1}) − kc·(x_i − x_{i−1})³
              + k·(x_{i+1} − x_i) + kc·(x_{i+1} − x_i)³ − c·x_i'

with x_0 = 0 (the wall) and no spring right of x_N, which carries + F.  At rest
with F fixed at 0 every x_i = 0 (the springs' forces balance only at zero
stretch, the cubic term keeping each spring's force monotonic).

    python benchmarks/chain.py 40 > chain40.toml
"""

from __future__ import annotations

import sys


def _spring(a: str, b: str) -> str:
    """The force of the spring from a to b on b's side: k·(b − a) + kc·(b − a)³."""
    d = f"({b} - {a})" if a != "0" else b
    return f"k*{d} + kc*{d}^3"


def chain_model(masses: int, *, requirements: bool = False) -> str:
    """The model file text of a chain of ``masses`` masses (output: the last one's x)."""
    if masses < 1:
        raise ValueError("a chain has at least one mass")
    xs = [f"x{i}" for i in range(1, masses + 1)]
    eqs = []
    for i, x in enumerate(xs):
        left = "0" if i == 0 else xs[i - 1]
        rhs = f"-({_spring(left, x)})"
        if i + 1 < masses:
            rhs += f" + {_spring(x, xs[i + 1])}"
        else:
            rhs += " + F"
        eqs.append(f'  "m*{x}\'\' = {rhs} - c*{x}\'",')
    text = [f'name = "chain of {masses} masses"',
            f'description = "{masses} masses, linear and cubic springs, force on the last"',
            "", "[parameters]", "m = 1", "k = 4", "kc = 0.5", "c = 0.3", "",
            "[model]", 'inputs = ["F"]', "equations = [", *eqs, "]",
            f'outputs = ["y = {xs[-1]}"]', "", "[operating_point]", "fixed = { F = 0 }",
            f"solve = [{', '.join(repr(x).replace(chr(39), chr(34)) for x in xs)}]", "",
            "[simulation]", "t_final = 20", 'input = { F = "step(t - 1)" }']
    if requirements:
        text += ["", "[requirements]", "settling_time = 30", "reference = 0.1"]
    return "\n".join(text) + "\n"


if __name__ == "__main__":
    sys.stdout.write(chain_model(int(sys.argv[1]) if len(sys.argv) > 1 else 5))
