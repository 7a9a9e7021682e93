"""Safe parser for transfer-function text such as ``"(s+2)/(s*(s^2+2*s+5))"``.

A hand-written tokenizer and recursive-descent parser over rational functions of ``s`` with exact
rational (:class:`fractions.Fraction`) coefficients. Nothing is ever evaluated by Python
(no ``eval``, ``exec`` or ``sympify``).

Grammar (whitespace is ignored)::

    expr    := term (("+" | "-") term)*
    term    := unary (("*" | "/") unary | implicit)*
    implicit:= unary starting with "s" or "("          # juxtaposition = "*"
    unary   := ("+" | "-") unary | power
    power   := atom (("^" | "**") exponent)?
    exponent:= ["+" | "-"] INTEGER | "(" ["+" | "-"] INTEGER ")"
    atom    := NUMBER | "s" | "(" expr ")"

``NUMBER`` is a decimal number with an optional exponent (``2``, ``0.5``, ``1e-3``, ``.25``).
Implicit multiplication (``4s^2``, ``2(s+1)``, ``(s+1)(s+2)``; not between two numbers, so
``2 3`` is an error) is on by default; turn it off with
``implicit_multiplication=False``. Exponents are integers with ``|n| <= 64``; the degree of the
result is limited to 200.

Sums are brought to a common denominator and the exact polynomial gcd of the result is cancelled
(``1/s + 1/s`` is ``2/s``); products and quotients keep the factors as written, so
``(s+1)/(s+1)`` stays a first-order over first-order function, as typed.

Every error is an :class:`flexctl.errors.ExpressionError` with a one-line message naming the
position (1-based) and the rule, e.g. ``expression: unexpected ')' at position 5 (expected a
number, 's' or '(')``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from flexctl.errors import ExpressionError

__all__ = ["parse_transfer_function", "parse_rational", "Rational"]

_MAX_LEN = 10_000
_MAX_EXP = 64
_MAX_DEG = 200

Poly = tuple[Fraction, ...]  # lowest degree first, no trailing zeros (zero poly = ())


def _trim(p: list[Fraction]) -> Poly:
    while p and p[-1] == 0:
        p.pop()
    return tuple(p)


def _add(a: Poly, b: Poly, sign: int = 1) -> Poly:
    n = max(len(a), len(b))
    out = [Fraction(0)] * n
    for i, x in enumerate(a):
        out[i] += x
    for i, x in enumerate(b):
        out[i] += sign * x
    return _trim(out)


def _mul(a: Poly, b: Poly) -> Poly:
    if not a or not b:
        return ()
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x == 0:
            continue
        for j, y in enumerate(b):
            out[i + j] += x * y
    return _trim(out)


def _divmod(a: Poly, b: Poly) -> tuple[Poly, Poly]:
    rem = list(a)
    if len(a) < len(b):
        return (), a
    q = [Fraction(0)] * (len(a) - len(b) + 1)
    lead = b[-1]
    for i in range(len(a) - len(b), -1, -1):
        c = rem[i + len(b) - 1] / lead
        q[i] = c
        if c:
            for j, y in enumerate(b):
                rem[i + j] -= c * y
    return _trim(q), _trim(rem[: len(b) - 1])


def _gcd(a: Poly, b: Poly) -> Poly:
    while b:
        _, r = _divmod(a, b)
        a, b = b, r
    if not a:
        return (Fraction(1),)
    lead = a[-1]
    return tuple(x / lead for x in a)


@dataclass(frozen=True)
class Rational:
    """A rational function ``num(s) / den(s)`` with exact coefficients (lowest degree first)."""

    num: Poly
    den: Poly

    @property
    def degree(self) -> int:
        """Larger of the numerator and denominator degrees."""
        return max(len(self.num), len(self.den)) - 1


def _const(x: Fraction) -> Rational:
    return Rational(_trim([x]), (Fraction(1),))


class _Parser:
    def __init__(self, text: str, implicit: bool) -> None:
        self.text = text
        self.implicit = implicit
        self.toks = self._tokenize(text)
        self.i = 0

    # -- tokens: (kind, value, position)
    def _error(self, pos: int, rule: str) -> ExpressionError:
        snippet = self.text if len(self.text) <= 60 else self.text[:57] + "..."
        return ExpressionError(f"expression: {rule} at position {pos + 1} (in {snippet!r})")

    def _tokenize(self, text: str) -> list[tuple[str, str, int]]:
        toks: list[tuple[str, str, int]] = []
        i, n = 0, len(text)
        while i < n:
            c = text[i]
            if c.isspace():
                i += 1
                continue
            if c.isdigit() or (c == "." and i + 1 < n and text[i + 1].isdigit()):
                j = i
                while j < n and text[j].isdigit():
                    j += 1
                if j < n and text[j] == ".":
                    j += 1
                    while j < n and text[j].isdigit():
                        j += 1
                if j < n and text[j] in "eE":
                    k = j + 1
                    if k < n and text[k] in "+-":
                        k += 1
                    if k < n and text[k].isdigit():
                        while k < n and text[k].isdigit():
                            k += 1
                        j = k
                toks.append(("num", text[i:j], i))
                i = j
                continue
            if c.isalpha() or c == "_":
                j = i
                while j < n and (text[j].isalnum() or text[j] == "_"):
                    j += 1
                name = text[i:j]
                if name != "s":
                    raise self._error(i, f"unknown name {name!r}: the only variable is s")
                toks.append(("s", name, i))
                i = j
                continue
            if text.startswith("**", i):
                toks.append(("op", "^", i))
                i += 2
                continue
            if c in "+-*/^()":
                toks.append(("op", c, i))
                i += 1
                continue
            raise self._error(i, f"unexpected character {c!r}")
        toks.append(("end", "", n))
        return toks

    def peek(self) -> tuple[str, str, int]:
        return self.toks[self.i]

    def take(self) -> tuple[str, str, int]:
        t = self.toks[self.i]
        self.i += 1
        return t

    def parse(self) -> Rational:
        if self.peek()[0] == "end":
            raise self._error(0, "empty expression")
        r = self.expr()
        kind, val, pos = self.peek()
        if kind != "end":
            rule = f"unexpected {val!r}"
            if not self.implicit and (kind in ("num", "s") or val == "("):
                rule += " (implicit multiplication is off: write '*')"
            raise self._error(pos, rule)
        return r

    def expr(self) -> Rational:
        left = self.term()
        while self.peek()[:2] in (("op", "+"), ("op", "-")):
            _, op, pos = self.take()
            right = self.term()
            left = self._sum(left, right, 1 if op == "+" else -1, pos)
        return left

    def _sum(self, a: Rational, b: Rational, sign: int, pos: int) -> Rational:
        if a.den == b.den:
            out = Rational(_add(a.num, b.num, sign), a.den)
        else:
            out = Rational(_add(_mul(a.num, b.den), _mul(b.num, a.den), sign), _mul(a.den, b.den))
        g = _gcd(out.num, out.den) if out.num else (Fraction(1),)
        if len(g) > 1:
            out = Rational(_divmod(out.num, g)[0], _divmod(out.den, g)[0])
        if not out.num:
            out = Rational((), (Fraction(1),))
        lead = out.den[-1]
        out = Rational(tuple(x / lead for x in out.num), tuple(x / lead for x in out.den))
        return self._check(out, pos)

    def _check(self, r: Rational, pos: int) -> Rational:
        if r.degree > _MAX_DEG:
            raise self._error(pos, f"degree exceeds {_MAX_DEG}")
        return r

    def term(self) -> Rational:
        left = self.unary()
        while True:
            kind, val, pos = self.peek()
            if kind == "op" and val in "*/":
                self.take()
                right = self.unary()
                if val == "*":
                    left = self._check(Rational(_mul(left.num, right.num),
                                                _mul(left.den, right.den)), pos)
                else:
                    if not right.num:
                        raise self._error(pos, "division by zero")
                    left = self._check(Rational(_mul(left.num, right.den),
                                                _mul(left.den, right.num)), pos)
            elif self.implicit and (kind == "s" or (kind == "op" and val == "(")):
                right = self.unary()
                left = self._check(Rational(_mul(left.num, right.num),
                                            _mul(left.den, right.den)), pos)
            else:
                return left

    def unary(self) -> Rational:
        kind, val, pos = self.peek()
        if kind == "op" and val in "+-":
            self.take()
            r = self.unary()
            if val == "-":
                return Rational(tuple(-x for x in r.num), r.den)
            return r
        return self.power()

    def _exponent(self) -> int:
        kind, val, pos = self.peek()
        paren = kind == "op" and val == "("
        if paren:
            self.take()
            kind, val, pos = self.peek()
        sign = 1
        if kind == "op" and val in "+-":
            self.take()
            sign = -1 if val == "-" else 1
            kind, val, pos = self.peek()
        if kind != "num" or not val.isdigit():
            raise self._error(pos, "exponent must be an integer")
        self.take()
        e = sign * int(val)
        if abs(e) > _MAX_EXP:
            raise self._error(pos, f"exponent must satisfy |n| <= {_MAX_EXP}")
        if paren:
            k, v, p = self.take()
            if (k, v) != ("op", ")"):
                raise self._error(p, "expected ')' after the exponent")
        return e

    def power(self) -> Rational:
        base = self.atom()
        kind, val, pos = self.peek()
        if kind == "op" and val == "^":
            self.take()
            e = self._exponent()
            if e < 0:
                if not base.num:
                    raise self._error(pos, "division by zero")
                base = Rational(base.den, base.num)
                e = -e
            num: Poly = (Fraction(1),)
            den: Poly = (Fraction(1),)
            for _ in range(e):
                num = _mul(num, base.num)
                den = _mul(den, base.den)
                if max(len(num), len(den)) - 1 > _MAX_DEG:
                    raise self._error(pos, f"degree exceeds {_MAX_DEG}")
            if not base.num and e > 0:
                num = ()
            return Rational(num, den)
        return base

    def atom(self) -> Rational:
        kind, val, pos = self.take()
        if kind == "num":
            try:
                return _const(Fraction(val))
            except (ValueError, ZeroDivisionError):
                raise self._error(pos, f"malformed number {val!r}") from None
        if kind == "s":
            return Rational((Fraction(0), Fraction(1)), (Fraction(1),))
        if kind == "op" and val == "(":
            r = self.expr()
            k, v, p = self.take()
            if (k, v) != ("op", ")"):
                what = "end of text" if k == "end" else repr(v)
                raise self._error(p, f"missing ')' for the '(' at position {pos + 1} "
                                     f"(found {what})")
            return r
        what = "end of text" if kind == "end" else repr(val)
        raise self._error(pos, f"unexpected {what} (expected a number, 's' or '(')")


def parse_rational(text: str, *, implicit_multiplication: bool = True) -> Rational:
    """Parse ``text`` into an exact :class:`Rational` function of ``s``."""
    if not isinstance(text, str):
        raise ExpressionError(f"expression: must be text (got {type(text).__name__})")
    if len(text) > _MAX_LEN:
        raise ExpressionError(f"expression: longer than {_MAX_LEN} characters")
    return _Parser(text, implicit_multiplication).parse()


def parse_transfer_function(
    text: str, *, implicit_multiplication: bool = True
) -> tuple[list[float], list[float]]:
    """Parse transfer-function text into ``(num, den)`` float coefficients, highest power first.

    The denominator is scaled to a leading coefficient of 1 (exactly, before rounding to float).

    Raises
    ------
    ExpressionError
        Unparsable text, a zero denominator, or coefficients that overflow a float.
    """
    r = parse_rational(text, implicit_multiplication=implicit_multiplication)
    if not r.num:
        raise ExpressionError("expression: the transfer function is identically zero")
    lead = r.den[-1]
    try:
        num = [float(x / lead) for x in reversed(r.num)]
        den = [float(x / lead) for x in reversed(r.den)]
    except OverflowError:
        raise ExpressionError("expression: a coefficient overflows a float") from None
    import math

    if not all(math.isfinite(x) for x in num + den):
        raise ExpressionError("expression: a coefficient overflows a float")
    return num, den
