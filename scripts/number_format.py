"""Number formatting shared by the scripts that write tables into docs/ (hertz.py, fem_accuracy.py)."""


def g4(x):
    """4 significant digits, trailing zeros kept; no '-0'; exponents as e+NN."""
    x = float(x) + 0.0
    if x == 0:
        return "0"
    s = f"{x:#.4g}"
    if "e" in s:
        mant, exp = s.split("e")
        s = f"{mant}e{int(exp):+03d}"
    return s
