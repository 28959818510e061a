"""The C side of an exported law: its header (the plain C interface a host calls) and the
glue around the object code (a handle's memory, the state kept across a failed step, the
error codes).

Every number the law needs (its gains, the nominal model, the reference and funnel tables,
the buffers' initial contents) is written as a C99 hexadecimal floating literal: the very
bits manipctl holds, no decimal rounding.

Layer: export (imports nothing of manipctl). Used by ``manipctl.export``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

#: the error codes of ``<prefix>_step`` (the header's enum), by suffix
STATUS = (("OK", 0, "the command is in tau_out"),
          ("NOT_FINITE", 1, "t, or an entry of q or dq, is NaN or infinite"),
          ("LEFT_FUNNEL", 2, "|q_i - q_d,i(t)| >= rho_i(t): the law is undefined there"),
          ("LAW_ERROR", 3, "the law's compiled code reported an error"),
          ("NULL_ARGUMENT", 4, "a pointer argument is NULL"))


def prefix_of(name: str) -> str:
    """The C prefix of a law's functions: ``manipctl_`` and its name, made an identifier."""
    return "manipctl_" + re.sub(r"\W", "_", name.lower().replace("-", "_"), flags=re.ASCII)


def literal(x: float) -> str:
    """``x`` exactly, as C99 writes it."""
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return float(x).hex()


def _table(values, per_line: int = 4) -> str:
    items = [literal(float(v)) for v in values] or ["0"]
    return ",\n".join("    " + ", ".join(items[i:i + per_line])
                      for i in range(0, len(items), per_line))


@dataclass(frozen=True)
class Library:
    """What the header and the glue say: the law, the scenario, the sizes, where in the
    float block the state, its rate and the held command lie."""

    prefix: str
    law: str
    scenario: str
    dof: int
    state: tuple              # the law's state blocks: (name, size) each
    rate_hz: float | None
    cpu: str
    triple: str
    version: str
    f_size: int
    i_size: int
    state_at: int             # offset of the law's state (y[2n:]) in the float block
    rate_at: int              # offset of its rate s' (the next step's increment)
    tau_at: int               # offset of the command held (held[H_APPLIED])

    @property
    def state_size(self) -> int:
        return sum(size for _, size in self.state)

    @property
    def macro(self) -> str:
        return self.prefix.upper()


def header(lib: Library) -> str:
    """The C header of the library (``<prefix>.h``)."""
    p, m = lib.prefix, lib.macro
    blocks = ", ".join(f"{name}[{size}]" for name, size in lib.state) or "none"
    rate = f"{lib.rate_hz:g} Hz" if lib.rate_hz else "no state: any rate"
    status = "\n".join(f"    /* {text} */\n    {m}_{name} = {code},"
                       for name, code, text in STATUS)
    return f"""\
/* {p}.h: the control law '{lib.law}' of the scenario '{lib.scenario}' as a
 * C library, written by manipctl {lib.version} (`manipctl export`); generated, do not edit.
 *
 * One _step is one sample of manipctl.policy(scenario) at {rate}: the
 * reference q_d(t), the funnel rho(t), the nominal model and the gains of the scenario
 * are baked in; the law's state advances by forward Euler over the period 1 / RATE_HZ,
 * whatever the t passed in (the time since the law's start). _step returns OK and writes
 * the command (DOF values) to tau_out, or returns an error code (NaN or infinite input,
 * outside the funnel: enum {p}_status) and writes nothing; a failed step
 * changes nothing (the state stays the last good step's). It never crashes on bad numbers.
 *
 * Limits: the object code is compiled for CPU {lib.cpu} ({lib.triple}): it runs only
 * where the CPU has that CPU's features (any CPU of the triple when it is "generic").
 * It needs libm and libc only. A handle is used by
 * one thread at a time; separate handles share nothing. _step allocates nothing, takes no
 * lock and makes no system call; _create and _destroy allocate and free.
 */
#ifndef {m}_H
#define {m}_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define {m}_DOF {lib.dof}
#define {m}_STATE_SIZE {lib.state_size}   /* the law's state: {blocks} */
#define {m}_RATE_HZ {lib.rate_hz or 0.0!r}

/* what {p}_step returns */
enum {p}_status {{
{status}
}};

typedef struct {p} {p};

/* A handle at the law's start (its state at its initial value); NULL if out of memory. */
{p} *{p}_create(void);

/* Back to the start: the state at its initial value, no command held. */
void {p}_reset({p} *law);

/* One sample at time t (s) of the measured q, dq (DOF values each): the command in
 * tau_out (DOF values) and OK, else an error code (the enum above) and tau_out
 * untouched. */
int {p}_step({p} *law, double t, const double *q, const double *dq,
        double *tau_out);

/* The law's state after the last step (STATE_SIZE values into out): returns
 * STATE_SIZE, or -1 for a NULL argument. */
int {p}_state(const {p} *law, double *out);

/* What the last failed step was about: NOT_FINITE: -1 for t, i for q[i], DOF + i for
 * dq[i]; LEFT_FUNNEL: the joint i (from 0); -1 otherwise. */
int {p}_error_index(const {p} *law);

void {p}_destroy({p} *law);

#ifdef __cplusplus
}}
#endif

#endif /* {m}_H */
"""


def glue(lib: Library, symbol: str, f0, i0, law_raised: int) -> str:
    """The C source around the object's entry ``symbol``: the handle holds the float and
    int64 blocks (initialized from ``f0``, ``i0``: the policy's arrays at its reset)."""
    p, m = lib.prefix, lib.macro
    keep = max(lib.state_size, 1)
    ints = ",\n".join("    " + ", ".join(f"INT64_C({int(v)})" for v in i0[k:k + 4])
                      for k in range(0, len(i0), 4))
    return f"""\
/* generated by manipctl export: the handle around the policy's compiled sample */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "{p}.h"

#define F_SIZE {lib.f_size}
#define I_SIZE {lib.i_size}
#define STATE_AT {lib.state_at}
#define RATE_AT {lib.rate_at}
#define TAU_AT {lib.tau_at}
#define KEEP {keep}

/* the policy's sample (object code from numba): -1, a joint outside the funnel, -2 - i for
   entry i of [q, dq] not finite, {law_raised} for an error reported by the compiled code */
int64_t {symbol}(double t, double *q, double *dq, double *f, int64_t *i);

static const double F0[F_SIZE] = {{
{_table(f0)}
}};
static const int64_t I0[I_SIZE] = {{
{ints}
}};

struct {p} {{
    double f[F_SIZE];
    int64_t i[I_SIZE];
    double state_before[KEEP];
    double rate_before[KEEP];
    int index;
}};

void {p}_reset({p} *law) {{
    if (law == NULL) return;
    memcpy(law->f, F0, sizeof F0);
    memcpy(law->i, I0, sizeof I0);
    law->index = -1;
}}

{p} *{p}_create(void) {{
    {p} *law = malloc(sizeof *law);
    if (law != NULL) {p}_reset(law);
    return law;
}}

void {p}_destroy({p} *law) {{ free(law); }}

int {p}_step({p} *law, double t, const double *q, const double *dq, double *tau_out) {{
    int64_t code;
    if (law == NULL || q == NULL || dq == NULL || tau_out == NULL) return {m}_NULL_ARGUMENT;
    if (!isfinite(t)) {{ law->index = -1; return {m}_NOT_FINITE; }}
    memcpy(law->state_before, law->f + STATE_AT, {m}_STATE_SIZE * sizeof(double));
    memcpy(law->rate_before, law->f + RATE_AT, {m}_STATE_SIZE * sizeof(double));
    code = {symbol}(t, (double *)q, (double *)dq, law->f, law->i);
    if (code == -1) {{
        memcpy(tau_out, law->f + TAU_AT, {m}_DOF * sizeof(double));
        law->index = -1;
        return {m}_OK;
    }}
    /* the state step the sample took is undone: a failed step changes nothing */
    memcpy(law->f + STATE_AT, law->state_before, {m}_STATE_SIZE * sizeof(double));
    memcpy(law->f + RATE_AT, law->rate_before, {m}_STATE_SIZE * sizeof(double));
    if (code >= 0) {{ law->index = (int)code; return {m}_LEFT_FUNNEL; }}
    if (code == {law_raised}) {{ law->index = -1; return {m}_LAW_ERROR; }}
    law->index = (int)(-2 - code);
    return {m}_NOT_FINITE;
}}

int {p}_state(const {p} *law, double *out) {{
    if (law == NULL || out == NULL) return -1;
    memcpy(out, law->f + STATE_AT, {m}_STATE_SIZE * sizeof(double));
    return {m}_STATE_SIZE;
}}

int {p}_error_index(const {p} *law) {{ return law == NULL ? -1 : law->index; }}
"""


def version_script(lib: Library) -> str:
    """The linker's version script: the library exports its interface only (the object's
    entry and numba's functions stay local)."""
    names = ("create", "reset", "step", "state", "error_index", "destroy")
    return "{\n  global:\n" + "".join(f"    {lib.prefix}_{n};\n" for n in names) + \
        "  local: *;\n};\n"
