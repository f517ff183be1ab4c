{{ banner }}
#ifndef {{ guard }}
#define {{ guard }}

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Every fixed-point field holds a raw {{ word_bits }}-bit integer: value = raw * 2^-FRAC in the
 * field's unit. Binary angles (uint32_t) have 2^32 per electrical revolution.
 */
{%- for d in defines %}
{{ d }}
{%- endfor %}

/* The fields as X(name, c_type, frac), in struct order (frac 0 for binary angles). */
#define {{ uc }}_INPUT_FIELDS(X)
{%- for f in inputs %} \
    X({{ f.name }}, {{ f.ctype }}, {{ f.frac }})
{%- endfor %}
#define {{ uc }}_OUTPUT_FIELDS(X)
{%- for f in outputs %} \
    X({{ f.name }}, {{ f.ctype }}, {{ f.frac }})
{%- endfor %}
#define {{ uc }}_STATE_FIELDS(X)
{%- for f in states %} \
    X({{ f.name }}, {{ f.ctype }}, {{ f.frac }})
{%- endfor %}

/* Inputs of one step, raw in their formats. The step clamps them to their ranges. */
typedef struct {
{%- for f in inputs %}
{{ f.doc }}
    {{ f.ctype }} {{ f.name }};
{%- endfor %}
{%- if no_inputs %}
    uint8_t unused_; /* C99 has no empty structs */
{%- endif %}
} {{ pf }}_inputs_t;

/*
 * Caller-side conversions into the input fields (from a raw value held in a wider integer,
 * and from engineering units): a value beyond a field's format saturates, it never wraps;
 * the step then clamps it to the declared range.
 */
{%- for l in conversions %}
{{ l }}
{%- endfor %}

/* Outputs of one step, raw in their formats. */
typedef struct {
{%- for f in outputs %}
{{ f.doc }}
    {{ f.ctype }} {{ f.name }};
{%- endfor %}
{%- if no_outputs %}
    uint8_t unused_; /* C99 has no empty structs */
{%- endif %}
} {{ pf }}_outputs_t;

/* The state carried from one step to the next. Initialize it with {{ pf }}_reset. */
typedef struct {
{%- for f in states %}
{{ f.doc }}
    {{ f.ctype }} {{ f.name }};
{%- endfor %}
{%- if no_states %}
    uint8_t unused_; /* C99 has no empty structs */
{%- endif %}
} {{ pf }}_state_t;

/* Set the state to its reset values. */
void {{ pf }}_reset({{ pf }}_state_t *s);

/* One control step: reads `in` and the state `s`, writes `out` and the next state to `s`.
 * Integer arithmetic only, no allocation, bounded time. */
void {{ pf }}_step({{ pf }}_state_t *s, const {{ pf }}_inputs_t *in, {{ pf }}_outputs_t *out);

#ifdef __cplusplus
}
#endif

#endif /* {{ guard }} */
