{{ banner }}
#include "{{ header_name }}"
{%- if uses_clamp %}

static float {{ pf }}_clampf(float x, float lo, float hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}
{%- endif %}
{%- if uses_min %}

static int32_t {{ pf }}_mini(int32_t a, int32_t b)
{
    return a < b ? a : b;
}
{%- endif %}
{%- if uses_wrap %}

/* x mod len in [0, len), for |x| below 2^24 (inv_len = 1/len). */
static float {{ pf }}_wrapf(float x, float len, float inv_len)
{
    float q = x * inv_len;
    int32_t k = (int32_t)q;
    if ((float)k > q) {
        k -= 1;
    }
    x -= (float)k * len;
    if (x >= len) {
        x -= len;
    }
    if (x < 0.0f) {
        x += len;
    }
    return x;
}
{%- endif %}
{%- for a in arrays %}

{{ a.comment }}
static const {{ a.ctype }} {{ a.name }}[{{ a.len }}] = {
{%- for r in a.rows %}
    {{ r }}
{%- endfor %}
};
{%- endfor %}
{%- if uses_sincos %}

/* cos and sin of ph (rad, |ph| below 2^20): the nearest of 64 sectors and a Taylor step
 * over the rest (at most pi/64): fourth order in the cosine, third in the sine. */
static void {{ pf }}_sincosf(float ph, float *c, float *s)
{
    const float x = ph * {{ sincos.per_rad }} + 0.5f;
    int32_t n = (int32_t)x;
    if ((float)n > x) {
        n -= 1;
    }
    const float l = (x - 0.5f - (float)n) * {{ sincos.step }};
    const float l2 = l * l;
    const float a = l2 * (0.5f - l2 * {{ sincos.k24 }});
    const float b = l * (1.0f - l2 * {{ sincos.k6 }});
    const uint32_t i = ((uint32_t)n & 63u) * 2u;
    const float c0 = {{ sincos.table }}[i], s0 = {{ sincos.table }}[i + 1u];
    *c = c0 - c0 * a - s0 * b;
    *s = s0 - s0 * a + c0 * b;
}
{%- endif %}
{%- if uses_rsqrt %}

/* 1/sqrt(x) for x > 0: a seed from the bits of x and three Newton steps (no division, no
 * square root). */
static float {{ pf }}_rsqrtf(float x)
{
    union { float f; uint32_t u; } v;
    v.f = x;
    v.u = 0x5f375a86u - (v.u >> 1);
    float y = v.f;
    y = y * (1.5f - 0.5f * x * y * y);
    y = y * (1.5f - 0.5f * x * y * y);
    y = y * (1.5f - 0.5f * x * y * y);
    return y;
}
{%- endif %}

void {{ pf }}_reset({{ pf }}_state_t *s)
{
{%- for l in reset %}
{{ l }}
{%- endfor %}
}

void {{ pf }}_step({{ pf }}_state_t *s, const {{ pf }}_inputs_t *in, {{ pf }}_outputs_t *out)
{
{%- for l in body %}
{{ l }}
{%- endfor %}
}
