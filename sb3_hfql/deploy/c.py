"""The greedy controller as C99: a header and a source file of const arrays and one function.

``export_c(model, "controller.c")`` writes ``controller.c`` and ``controller.h``. The header
declares::

    #define <NAME>_N_INPUTS  d
    #define <NAME>_N_OUTPUTS k      /* Box: action dimensions; Discrete: 1 (the action index) */
    #define <NAME>_DISCRETE  0 or 1
    int <name>_act(const double observation[d], double action[k]);

``<name>_act`` returns 0, or -1 (leaving ``action`` untouched) when an input is NaN or infinite,
where ``predict`` raises. It allocates nothing, uses no library (not even ``<math.h>``), and
repeats the kernels' arithmetic operation for operation and in the same order (see
:mod:`sb3_hfql.deploy.controller`), so on the same machine its actions equal
``predict(obs, deterministic=True)`` to the last bit before ``predict`` rounds a Box action to
the space's dtype. Numbers are written as shortest round-trip decimals, which every C99
compiler reads back exactly. Bit-identical results need IEEE double arithmetic without fused
multiply-adds: ``-std=c99`` implies ``-ffp-contract=off`` in GCC; with ``-std=gnu99`` and an
FMA target (``-march=native``), or ``-ffast-math``, actions differ from ``predict`` by rounding.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from sb3_hfql.deploy.controller import UNIT, DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.files import write_texts


def _number(value: float) -> str:
    value = float(value)
    if not np.isfinite(value):
        raise DeployError(f"the controller holds the non-finite number {value}; C constants must be finite")
    text = repr(value)
    return text if any(ch in text for ch in ".eE") else text + ".0"


def _vector(values: Any) -> str:
    return "{" + ", ".join(_number(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)) + "}"


def _matrix(rows: Any) -> str:
    rows = np.asarray(rows, dtype=np.float64)
    return "{\n    " + ",\n    ".join(_vector(row) for row in rows) + "\n}"


def _check_name(name: str) -> str:
    if not (name.isidentifier() and name.isascii()):
        raise DeployError(
            f"C name {name!r} is not a C identifier; use letters, digits and _ (not starting with a digit)"
        )
    return name


def c_sources(
    controller: GreedyController, name: str = "hfql_controller", header_name: str | None = None
) -> tuple[str, str]:
    """The (source, header) texts of a controller; ``header_name`` is what the source includes."""
    name = _check_name(name)
    macro = name.upper()
    header_name = header_name or f"{name}.h"
    d, k, r, j = controller.n_inputs, controller.action_dim, len(controller.rules), controller.n_candidates
    arrays = controller.arrays()
    crisp = controller.membership == "crisp"
    inputs = ", ".join(f"{v.name} in [{v.low!r}, {v.high!r}]" for v in controller.inputs)
    if controller.discrete:
        outputs = f"action[0]: the index (0 .. {j - 1}) of the candidate with the largest blended q"
    else:
        outputs = ", ".join(f"action[{m}]: {controller.action_names[m]}" for m in range(k))
    header = f"""/* Greedy controller exported by sb3-hfql: {r} {controller.membership} rules.
 * Inputs: {inputs}.
 * Outputs: {outputs}.
 * Generated file: regenerate it with sb3_hfql.deploy.export_c rather than editing it. */
#ifndef {macro}_H
#define {macro}_H

#define {macro}_N_INPUTS {d}
#define {macro}_N_OUTPUTS {k}
#define {macro}_DISCRETE {1 if controller.discrete else 0}

/* The greedy action for one observation. Inputs outside their range act as the nearest bound.
 * Returns 0, or -1 (action untouched) if an input is NaN or infinite. Allocates nothing. */
int {name}_act(const double observation[{macro}_N_INPUTS], double action[{macro}_N_OUTPUTS]);

#endif /* {macro}_H */
"""
    top = controller.lattice_high - (0.5 if crisp else 0.0)
    lines = [
        f"/* Greedy controller exported by sb3-hfql (see {header_name}). Inputs: {inputs}. */",
        f'#include "{header_name}"',
        "",
        f"#define N_INPUTS {macro}_N_INPUTS",
        f"#define N_OUTPUTS {macro}_N_OUTPUTS",
        f"#define N_RULES {r}",
        f"#define N_CANDIDATES {j}",
        "",
        f"static const double OBS_LOW[N_INPUTS] = {_vector(controller.obs_low)};",
        f"static const double OBS_HIGH[N_INPUTS] = {_vector(controller.obs_high)};",
        f"static const double LATTICE_HIGH[N_INPUTS] = {_vector(controller.lattice_high)};",
        f"static const double LATTICE_TOP[N_INPUTS] = {_vector(top)};",
        "/* Rule weights: the height of each rule's membership function. */",
        f"static const double WEIGHT[N_RULES] = {_vector(arrays['weight'])};",
    ]
    if controller.match == "grid":
        shape = controller.root_shape
        strides = np.ones(d, dtype=np.int64)
        for m in range(d - 2, -1, -1):
            strides[m] = strides[m + 1] * shape[m + 1]
        corners = 1 if crisp else 2**d
        lines += [
            "/* A uniform grid: the rules around a point are found from its position (C order). */",
            f"static const long ROOT_SHAPE[N_INPUTS] = {{{', '.join(str(int(s)) for s in shape)}}};",
            f"static const long ROOT_STRIDES[N_INPUTS] = {{{', '.join(str(int(s)) for s in strides)}}};",
            f"#define N_MATCH {corners}",
        ]
        if crisp:
            body = f"""    long root = 0;
    int k;
    (void)candidate;
    for (k = 0; k < N_INPUTS; ++k) {{
        double position = t[k] / {_number(UNIT)};
        long m = (long)position;
        if (m < 0) m = 0;
        if (m > ROOT_SHAPE[k] - 1) m = ROOT_SHAPE[k] - 1;
        root += m * ROOT_STRIDES[k];
    }}
    *rule = (int)root;
    return 1.0 * WEIGHT[root];"""
        else:
            body = f"""    long root = 0;
    double mu = 1.0;
    int k;
    for (k = 0; k < N_INPUTS; ++k) {{
        double position = t[k] / {_number(UNIT)};
        long m = (long)position;
        double fraction;
        if (m < 0) m = 0;
        if (m > ROOT_SHAPE[k] - 2) m = ROOT_SHAPE[k] - 2;
        fraction = position - (double)m;
        if ((candidate >> k) & 1) {{
            m += 1;
            mu *= fraction;
        }} else {{
            mu *= 1.0 - fraction;
        }}
        root += m * ROOT_STRIDES[k];
    }}
    *rule = (int)root;
    return mu * WEIGHT[root];"""
    else:
        lines += [
            "/* Each rule's set on each input, on the rule lattice: centre and half-width. */",
            f"static const double CENTRE[N_RULES][N_INPUTS] = {_matrix(arrays['centre'])};",
            f"static const double HALF_WIDTH[N_RULES][N_INPUTS] = {_matrix(arrays['half_width'])};",
            "#define N_MATCH N_RULES",
        ]
        if crisp:
            test = """        if (t[k] < c - w || t[k] >= c + w) return 0.0;"""
        else:
            test = """        double diff = t[k] - c;
        double gap = diff < 0.0 ? -diff : diff;
        if (gap >= w) return 0.0;
        mu *= 1.0 - gap / w;"""
        body = f"""    double mu = WEIGHT[candidate];
    int k;
    *rule = candidate;
    for (k = 0; k < N_INPUTS; ++k) {{
        double c = CENTRE[candidate][k];
        double w = HALF_WIDTH[candidate][k];
{test}
    }}
    return mu;"""
    if controller.discrete:
        lines.append(f"static const double Q[N_RULES][N_CANDIDATES] = {_matrix(arrays['q'])};")
    else:
        lines += [
            "/* Each rule's greedy candidate action. */",
            f"static const double CONSEQUENT[N_RULES][N_OUTPUTS] = {_matrix(arrays['consequent'])};",
            f"static const double CANDIDATE_LOW[N_OUTPUTS] = {_vector(controller.candidate_low)};",
            f"static const double CANDIDATE_HIGH[N_OUTPUTS] = {_vector(controller.candidate_high)};",
            f"static const double ACTION_LOW[N_OUTPUTS] = {_vector(controller.action_low)};",
            f"static const double ACTION_HIGH[N_OUTPUTS] = {_vector(controller.action_high)};",
        ]
    lines += [
        "",
        "/* The activation of the candidate-th rule of the match set at lattice point t (0: inactive). */",
        "static double activation(int candidate, const double t[N_INPUTS], int *rule)",
        "{",
        body,
        "}",
        "",
    ]
    # sum_i (mu_i / sum mu) * row_i into `into`, for the rules of the match set (kernels' order)
    into, row, j_or_k, count = (
        ("values", "Q", "j", "N_CANDIDATES")
        if controller.discrete
        else ("out", "CONSEQUENT", "k", "N_OUTPUTS")
    )
    declare = "    int j, best = 0;\n" if controller.discrete else ""
    blend = f"""    double {into}[{count}];
{declare}    for ({j_or_k} = 0; {j_or_k} < {count}; ++{j_or_k}) {into}[{j_or_k}] = 0.0;
    if (total > 0.0) {{
        double scale = 1.0 / total;
        for (n = 0; n < N_MATCH; ++n) {{
            double mu = activation(n, t, &rule);
            if (mu > 0.0) {{
                mu *= scale;
                for ({j_or_k} = 0; {j_or_k} < {count}; ++{j_or_k}) {into}[{j_or_k}] += mu * {row}[rule][{j_or_k}];
            }}
        }}
    }}
"""
    if controller.discrete:
        blend += """    for (j = 1; j < N_CANDIDATES; ++j) {
        if (values[j] > values[best]) best = j;
    }
    action[0] = (double)best;"""
    else:
        blend += """    for (k = 0; k < N_OUTPUTS; ++k) {
        double a = out[k];
        a = a > CANDIDATE_LOW[k] ? a : CANDIDATE_LOW[k];
        a = a < CANDIDATE_HIGH[k] ? a : CANDIDATE_HIGH[k];
        a = a > ACTION_LOW[k] ? a : ACTION_LOW[k];
        a = a < ACTION_HIGH[k] ? a : ACTION_HIGH[k];
        action[k] = a;
    }"""
    lines += [
        f"int {name}_act(const double observation[N_INPUTS], double action[N_OUTPUTS])",
        "{",
        "    double t[N_INPUTS];",
        "    double total = 0.0;",
        "    int n, k, rule = 0;",
        "    for (k = 0; k < N_INPUTS; ++k) {",
        "        double x = observation[k];",
        "        if (!(x - x == 0.0)) return -1; /* NaN or infinite */",
        "    }",
        "    for (k = 0; k < N_INPUTS; ++k) {",
        "        double span = OBS_HIGH[k] - OBS_LOW[k];",
        "        double v = (observation[k] - OBS_LOW[k]) * (LATTICE_HIGH[k] / span);",
        "        v = v > 0.0 ? v : 0.0;",
        "        t[k] = v < LATTICE_TOP[k] ? v : LATTICE_TOP[k];",
        "    }",
        "    for (n = 0; n < N_MATCH; ++n) {",
        "        double mu = activation(n, t, &rule);",
        "        if (mu > 0.0) total += mu;",
        "    }",
        blend,
        "    return 0;",
        "}",
        "",
    ]
    return "\n".join(lines), header


def export_c(
    model: Any,
    path: str | os.PathLike,
    name: str | None = None,
    input_names: Any = None,
    action_names: Any = None,
) -> tuple[Path, Path]:
    """Write the greedy controller of ``model`` as C99: ``path`` (``.c``) and the header beside it
    (``.h``), atomically; returns both paths.

    :param name: the C prefix of the function and macros (default: the file's stem, e.g.
        ``controller.c`` gives ``controller_act``)
    """
    source_path = Path(path)
    if source_path.suffix != ".c":
        raise DeployError(
            f"export_c writes a .c file (and its .h); got {source_path}, give a path ending in .c"
        )
    header_path = source_path.with_suffix(".h")
    if name is None:
        name = source_path.stem.replace("-", "_").replace(".", "_")
        if not name.isidentifier() or not name.isascii():
            name = "hfql_controller"
    controller = greedy_controller(model, input_names, action_names)
    source, header = c_sources(controller, name, header_path.name)
    write_texts({header_path: header, source_path: source})
    return source_path, header_path
