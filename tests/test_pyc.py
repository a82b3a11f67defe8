"""The Python-subset translator (codegen/pyc.py): a class translated to C computes what the
Python class computes, bit for bit (Python's min/max on NaN, tuple assignment, true division,
loops, branches), and a construct outside the subset is refused naming the method and line."""
import math
import subprocess

import pytest

from codegen.pyc import PRELUDE, ClassTranslator, Unsupported, params_struct
from fmus.build_me import CompilerNotFoundError, find_compiler

LIMIT = 2.5


class Toy:
    def __init__(self, p, gain: float):
        self.gain = gain * p["k"]
        self.a, self.b = 1.0, 2.0
        self.n = 0
        self.w = [0.5] * 3

    def swap(self, x: float) -> float:
        self.a, self.b = self.b, self.a + x           # right-hand sides first, as Python
        return self.a / self.b

    def clip(self, x: float, y: float) -> float:
        return min(max(x, -LIMIT), y)                 # Python's min/max: NaN passes as in Python

    def count(self, m: int) -> float:
        total = 0.0
        for i in range(m):
            if i > 1 and i < 100:
                total += i / 3
            elif i == 1:
                total -= math.sin(self.gain)
            else:
                total = total * 2.0
        self.n += m
        return total + self.n / 7

    def bits(self, m: int) -> float:
        out = 0
        i = 0
        while i < m and out < 1000:                   # while; << of ints
            out = out + (1 << i)
            i += 1
        return out / 3

    def acc(self, x: float) -> float:
        self.w[1] += x                                # augmented assignment to a subscript
        self.w[2] -= self.w[1] * x
        return self.w[2]


class Bad:
    def __init__(self, p):
        self.v = [1.0, 2.0]

    def f(self, x: float) -> float:
        return sum(self.v) * x


class BadOp:
    def __init__(self, p):
        self.v = 1.0

    def f(self, x: float) -> float:
        return x % self.v


def test_unsupported_construct_is_named():
    with pytest.raises(Unsupported, match=r"Bad.__init__, line 3: expression \(\[1.0, 2.0\]\)"):
        ClassTranslator(Bad)
    with pytest.raises(Unsupported, match=r"BadOp.f, line 6: operator \(x % self.v\)"):
        ClassTranslator(BadOp)


def test_translated_class_matches_python(tmp_path):
    try:
        cc = find_compiler()
    except CompilerNotFoundError as e:
        pytest.skip(str(e))
    t = ClassTranslator(Toy)
    calls = [("swap", (0.1,)), ("swap", (3.3,)), ("clip", (math.nan, 1.0)), ("clip", (-7.0, math.nan)),
             ("clip", (0.3, 0.2)), ("count", (5,)), ("count", (2,)), ("swap", (-1e-300,)),
             ("bits", (5,)), ("bits", (20,)), ("acc", (0.3,)), ("acc", (-1.7,))]
    py = Toy({"k": 3.0}, 0.7)
    want = [getattr(py, m)(*a) for m, a in calls]
    body = "\n".join(f"    printf(\"%a\\n\", Toy_{m}(&s, {', '.join(_c(v) for v in a)}));" for m, a in calls)
    src = "\n".join(["#include <math.h>", "#include <stdio.h>", "#include <stdlib.h>", PRELUDE,
                     params_struct(["k"]), t.struct(), t.functions(),
                     "int main(void) {", "    Params p = {3.0};", "    Toy s;", "    Toy_init(&s, &p, 0.7);",
                     body, "    return 0;", "}"])
    (tmp_path / "toy.c").write_text(src)
    exe = tmp_path / "toy"
    r = subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-o", str(exe),
                        str(tmp_path / "toy.c"), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr + src
    got = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert len(got) == len(calls)
    for (m, a), w, g in zip(calls, want, got):
        g = float.fromhex(g) if g not in ("nan", "-nan") else math.nan
        assert (math.isnan(w) and math.isnan(g)) or g.hex() == float(w).hex(), (m, a, w, g)


def _c(v):
    if isinstance(v, int):
        return str(v)
    return "NAN" if math.isnan(v) else repr(v)
