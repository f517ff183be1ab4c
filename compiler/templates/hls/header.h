{{ banner }}
#ifndef {{ guard }}
#define {{ guard }}

#include "ap_int.h"

// Every fixed-point field holds a raw integer of exactly its format's width:
// value = raw * 2^-FRAC in the field's unit. Binary angles (ap_uint<32>) have 2^32 per
// electrical revolution.
{%- for d in defines %}
{{ d }}
{%- endfor %}

// The fields as X(name, type, frac), in struct order (frac 0 for binary angles).
#define {{ uc }}_INPUT_FIELDS(X)
{%- for f in inputs %} \
    X({{ f.name }}, {{ f.ty }}, {{ f.frac }})
{%- endfor %}
#define {{ uc }}_OUTPUT_FIELDS(X)
{%- for f in outputs %} \
    X({{ f.name }}, {{ f.ty }}, {{ f.frac }})
{%- endfor %}
#define {{ uc }}_STATE_FIELDS(X)
{%- for f in states %} \
    X({{ f.name }}, {{ f.ty }}, {{ f.frac }})
{%- endfor %}

// Inputs of one step, raw in their formats. The step clamps them to their ranges.
struct {{ pf }}_inputs_t {
{%- for f in inputs %}
{{ f.doc }}
    {{ f.ty }} {{ f.name }};
{%- endfor %}
};

// Outputs of one step, raw in their formats.
struct {{ pf }}_outputs_t {
{%- for f in outputs %}
{{ f.doc }}
    {{ f.ty }} {{ f.name }};
{%- endfor %}
};

// The state carried from one step to the next.
struct {{ pf }}_state_t {
{%- for f in states %}
{{ f.doc }}
    {{ f.ty }} {{ f.name }};
{%- endfor %}
};

// The state after reset.
void {{ pf }}_reset({{ pf }}_state_t &s);

// One control step as a pure function: from the inputs and the state before the step, the
// outputs and the next state. The caller holds the state (one per axis for multi-axis use),
// so the step has no loop-carried dependency and pipelines at any initiation interval.
// {{ step_role }}
void {{ pf }}_step(const {{ pf }}_inputs_t &in, const {{ pf }}_state_t &s, {{ pf }}_outputs_t &out, {{ pf }}_state_t &next);

// One axis with its state in registers inside: each call is one step; with `reset` set the
// step starts from the reset state (as after power-up). Bit-exact with {{ pf }}_step from the
// carried state.
// {{ top_role }}
void {{ pf }}_top(const {{ pf }}_inputs_t &in, {{ pf }}_outputs_t &out, bool reset);

#endif // {{ guard }}
