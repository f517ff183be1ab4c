{{ banner }}
#ifndef {{ guard }}
#define {{ guard }}

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif
{%- for l in lists %}

/* {{ l.what }}: engineering units (angles in rad). */
#define {{ uc }}_{{ l.macro_name }}_FIELDS(X)
{%- for f in l.fields %} \
    X({{ f.name }}, float, 0)
{%- endfor %}
{%- if l.fields.is_empty() %}
    /* none */
{%- endif %}
typedef struct {
{%- for f in l.fields %}
    float {{ f.name }}; {{ f.doc }}
{%- endfor %}
{%- if l.fields.is_empty() %}
    char unused; /* C99 has no empty structs */
{%- endif %}
} {{ pf }}_{{ l.type_name }}_t;
{%- endfor %}

/* Set the state to its reset values. */
void {{ pf }}_reset({{ pf }}_state_t *s);

/* One control step in float: reads `in` and the state `s`, writes `out` and the next state
 * to `s`. No libm, no division, no allocation, bounded time. */
void {{ pf }}_step({{ pf }}_state_t *s, const {{ pf }}_inputs_t *in, {{ pf }}_outputs_t *out);

#ifdef __cplusplus
}
#endif

#endif /* {{ guard }} */
