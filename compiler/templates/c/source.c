{{ banner }}
#include "{{ header_name }}"

/*
 * The numeric contract's primitives (docs/numeric-contract.md). Intermediates are int64_t;
 * quantize bounds them by 2^62 in magnitude, so nothing below overflows. Negative values
 * are never shifted left (multiplied by a power of two instead) and are shifted right
 * only in the portable floor form.
 */
{%- if uses.sat %}

/* Saturate to the {{ wt }} range. */
static int64_t {{ pf }}_sat(int64_t x)
{
    return x < {{ wmin }} ? {{ wmin }} : x > {{ wmax }} ? {{ wmax }} : x;
}
{%- endif %}
{%- if uses.floor_shr %}

/* floor(x / 2^s), 0 <= s <= 62 (>> of a negative value is implementation-defined in C). */
static int64_t {{ pf }}_floor_shr(int64_t x, int s)
{
    return x >= 0 ? x >> s : ~(~x >> s);
}
{%- endif %}
{%- if uses.round_shr %}

/* floor(x / 2^s + 1/2), 1 <= s <= 62: round half up. */
static int64_t {{ pf }}_round_shr(int64_t x, int s)
{
    return {{ pf }}_floor_shr(x + ((int64_t)1 << (s - 1)), s);
}
{%- endif %}
{%- if uses.clamp %}

static int64_t {{ pf }}_clamp(int64_t x, int64_t lo, int64_t hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}
{%- endif %}
{%- if uses.loc %}

/* A location on an axis: lower node i, upper node j, weight w of node j in [0, 2^{{ wb }}]. */
typedef struct {
    int32_t i;
    int32_t j;
    int32_t w;
} {{ pf }}_loc_t;
{%- endif %}
{%- if uses.locate_linear %}

/* Locate raw x on a linear axis of len >= 2 nodes; x0, t_max, k and shift are raw in the
 * input's format, chosen by pmsmc (contract, "locate"). */
static {{ pf }}_loc_t {{ pf }}_locate_linear(int64_t x, int64_t x0, int64_t t_max, int64_t k, int shift, int32_t len)
{
    const int64_t one = (int64_t)1 << {{ wb }};
    const int64_t end = (int64_t)(len - 1) * one;
    const int64_t t = {{ pf }}_clamp(x - x0, 0, t_max);
    int64_t pos = (t * k) >> shift; /* t >= 0: the plain shift is the floor */
    int64_t i;
    {{ pf }}_loc_t l;
    if (pos > end) {
        pos = end;
    }
    i = pos >> {{ wb }};
    if (i > len - 2) {
        i = len - 2;
    }
    l.i = (int32_t)i;
    l.j = (int32_t)(i + 1);
    l.w = (int32_t)(pos - i * one);
    return l;
}
{%- endif %}
{%- if uses.locate_angle %}

/* Locate binary angle theta on a periodic axis of len >= 2 positions per revolution, node 0
 * at binary angle offset (contract, "locate"). */
static {{ pf }}_loc_t {{ pf }}_locate_angle(uint32_t theta, uint32_t offset, uint32_t len)
{
    /* (theta - offset) mod 2^32, written without unsigned wrap-around */
    const uint32_t t = theta >= offset ? theta - offset : theta + (UINT32_MAX - offset) + 1u;
    const uint64_t pos = ((uint64_t)t * len) >> {{ angle_shift }};
    const uint32_t i = (uint32_t)(pos >> {{ wb }});
    {{ pf }}_loc_t l;
    l.i = (int32_t)i;
    l.j = i + 1u == len ? 0 : (int32_t)(i + 1u);
    l.w = (int32_t)(pos & {{ wb_mask }});
    return l;
}
{%- endif %}
{%- if !uses.interp.is_empty() %}

/* a + round_shr((b - a) * w, {{ wb }}): the value at weight w between a (w = 0) and b. */
static int64_t {{ pf }}_lerp(int64_t a, int64_t b, int32_t w)
{
    return a + {{ pf }}_round_shr((b - a) * w, {{ wb }});
}
{%- endif %}
{%- for h in interp_helpers %}

{{ h }}
{%- endfor %}
{%- if uses.rsqrt %}

/* S[k] = round(2^30 / sqrt(1 + k/8)), k = 0..24: 1/sqrt(m) at m = 1, 1.125, ..., 4 in Q1.30. */
static const int32_t {{ pf }}_rsqrt_seed[25] = {
{%- for r in seed %}
    {{ r }}
{%- endfor %}
};

/* 1/sqrt(x) for raw x > 0 with fx fraction bits, as a raw value with fo fraction bits, not
 * yet saturated (contract, "rsqrt"): normalize to m = M * 2^30, M in [1, 4), seed by linear
 * interpolation, two Newton steps in Q30. */
static int64_t {{ pf }}_rsqrt(uint64_t x, int fx, int fo)
{
    int e = 0;
    int s, q, k, n, sh;
    uint64_t u;
    int64_t m, d, r, y;
    /* e = floor(log2 x), by a fixed six-step binary search (constant time) */
    u = x;
    if (u >> 32) { u >>= 32; e += 32; }
    if (u >> 16) { u >>= 16; e += 16; }
    if (u >> 8) { u >>= 8; e += 8; }
    if (u >> 4) { u >>= 4; e += 4; }
    if (u >> 2) { u >>= 2; e += 2; }
    if (u >> 1) { e += 1; }
    s = (e - 30 - fx) % 2 == 0 ? e - 30 : e - 31;
    m = (int64_t)(s >= 0 ? x >> s : x * ((uint64_t)1 << -s)); /* in [2^30, 2^32) */
    q = s + 30 - fx; /* even: x = M * 2^q */
    d = m - ((int64_t)1 << 30);
    k = (int)(d >> 27);
    r = d & (((int64_t)1 << 27) - 1);
    y = {{ pf }}_rsqrt_seed[k]
        + {{ pf }}_floor_shr(((int64_t){{ pf }}_rsqrt_seed[k + 1] - {{ pf }}_rsqrt_seed[k]) * r, 27);
    for (n = 0; n < 2; n++) {
        /* all quantities are non-negative here: plain shifts */
        const int64_t t = (y * y) >> 30;
        const int64_t v = (m * t) >> 30;
        y = (y * (3 * ((int64_t)1 << 30) - v)) >> 31;
    }
    /* rescale(y, 30 + q/2, fo). y is in [2^29, 2^31): a left shift by more than 31 bits
     * saturates any format, a right shift by more than 62 bits gives 0. */
    sh = fo - (30 + q / 2);
    if (sh >= 0) {
        return sh > 31 ? INT64_MAX : y * ((int64_t)1 << sh);
    }
    return -sh > 62 ? 0 : {{ pf }}_round_shr(y, -sh);
}
{%- endif %}
{%- if uses.disk_limit %}

/* The result of a disk limit: the limited vector, and the scale factor applied in Q30. */
typedef struct {
    {{ wt }} v[2];
    int64_t s;
} {{ pf }}_pair_t;

/* Limit the vector (x, y) to a disk, keeping its direction (contract, "disklimit"). xf, yf:
 * the operands rounded to a common format f; xo, yo: the operands rescaled to the result
 * format; r2: the squared radius, raw with fsq = 2f fraction bits; w = 1/|(xf, yf)| with fw
 * fraction bits; r_raw: the radius, so that round_shr(r_raw * w, rs) is the scale factor in
 * Q30 (at most 1); sh = 30 + f - fo. */
static {{ pf }}_pair_t {{ pf }}_disk_limit(int64_t xf, int64_t yf, int64_t xo, int64_t yo, uint64_t r2, int fsq, int fw, int64_t r_raw, int rs, int sh)
{
    /* |xf|, |yf| <= 2^{{ word_bits - 1 }}: each square fits int64_t, their sum uint64_t */
    const uint64_t sq = (uint64_t)(xf * xf) + (uint64_t)(yf * yf);
    int64_t w, s;
    {{ pf }}_pair_t o;
    if (sq <= r2) {
        o.v[0] = ({{ wt }}){{ pf }}_sat(xo);
        o.v[1] = ({{ wt }}){{ pf }}_sat(yo);
        o.s = (int64_t)1 << 30;
        return o;
    }
    w = {{ pf }}_rsqrt(sq, fsq, fw);
    s = {{ pf }}_round_shr(r_raw * w, rs);
    if (s > ((int64_t)1 << 30)) {
        s = (int64_t)1 << 30;
    }
    o.v[0] = ({{ wt }}){{ pf }}_sat(sh > 0 ? {{ pf }}_round_shr(xf * s, sh) : xf * s);
    o.v[1] = ({{ wt }}){{ pf }}_sat(sh > 0 ? {{ pf }}_round_shr(yf * s, sh) : yf * s);
    o.s = s;
    return o;
}
{%- endif %}
{%- for t in tables %}

{{ t.comment }}
static const {{ tt }} {{ t.name }}[{{ t.len }}] = {
{%- for r in t.rows %}
    {{ r }}
{%- endfor %}
};
{%- endfor %}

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
