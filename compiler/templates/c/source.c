{{ banner }}
#include "{{ header_name }}"

/*
 * The numeric contract (docs/numeric-contract.md) in C99. Every intermediate below fits the
 * type it is computed in (pmsmc proved it for every raw input and state value), so nothing
 * overflows. Right shifts of negative values are arithmetic (floor); the typedef checks that
 * the compiler does so.
 */
typedef char {{ pf }}_arithmetic_shift_check[((-5) >> 1) == -3 ? 1 : -1];

static int32_t {{ pf }}_clamp32(int32_t x, int32_t lo, int32_t hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}
{%- if uses_clamp64 %}

static int64_t {{ pf }}_clamp64(int64_t x, int64_t lo, int64_t hi)
{
    return x < lo ? lo : x > hi ? hi : x;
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
{%- if uses_trig16 %}

/* One of the cosine pair: C16[i] + floor((C16[i+1] - C16[i]) w / 2^15), i the top 8 bits of
 * the phase, w the next 15 (contract, "trig", Lerp16). */
static int32_t {{ pf }}_cos16(uint32_t ph)
{
    const uint32_t i = ph >> 24;
    const int32_t w = (int32_t)((ph >> 9) & 0x7FFFu);
    const int32_t a = {{ pf }}_trig16[i];
    const int32_t b = {{ pf }}_trig16[i + 1u];
    return a + (((b - a) * w) >> 15);
}

/* cos and sin of the binary angle ph, 15 fraction bits. */
static void {{ pf }}_trig16_pair(uint32_t ph, int32_t *c, int32_t *s)
{
    *c = {{ pf }}_cos16(ph);
    *s = {{ pf }}_cos16((uint32_t)(((uint64_t)ph + 0xC0000000u) & 0xFFFFFFFFu));
}
{%- endif %}
{%- if uses_trig32 %}

/* cos and sin of the binary angle ph, 30 fraction bits: the nearest of 64 sectors (table in
 * Q30) and a third-order Taylor step over the remaining angle (contract, "trig", Taylor32). */
static void {{ pf }}_trig32_pair(uint32_t ph, int32_t *c, int32_t *s)
{
    /* the nearest sector k in 0..64 (64 is sector 0 one turn later) and the angle left */
    const uint32_t k = (uint32_t)(((uint64_t)ph + 0x2000000u) >> 26);
    const int32_t l = (int32_t)((int64_t)ph - ((int64_t)k << 26));
    const uint32_t i = k & 63u;
    /* the remaining angle in Q31 rad: l pi, K = round(pi 2^29) */
    const int32_t x = (int32_t)(((int64_t)l * INT64_C(1686629713)) >> 29);
    const int32_t x2 = (int32_t)(((int64_t)x * x) >> 31);
    const int32_t a = (x2 >> 1) - (int32_t)(((int64_t)(int32_t)(((int64_t)x2 * x2) >> 31) * INT64_C(178956971)) >> 32); /* x^2/2 - x^4/24 */
    const int32_t x3 = (int32_t)(((int64_t)x * x2) >> 31);
    const int32_t b = x - (int32_t)(((int64_t)x3 * INT64_C(715827883)) >> 32); /* x - x^3/6 */
    const int32_t c0 = {{ pf }}_trig32[2u * i];
    const int32_t s0 = {{ pf }}_trig32[2u * i + 1u];
    *c = c0 - (int32_t)(((int64_t)c0 * a) >> 31) - (int32_t)(((int64_t)s0 * b) >> 31);
    *s = s0 - (int32_t)(((int64_t)s0 * a) >> 31) + (int32_t)(((int64_t)c0 * b) >> 31);
}
{%- endif %}
{%- if uses_disk || uses_disk64 %}

/* x * 2^k for k >= 0, floor(x / 2^-k) for k < 0 (|k| <= 30; the result fits). */
static int32_t {{ pf }}_scale(int32_t x, int k)
{
    return k >= 0 ? x * ((int32_t)1 << k) : x >> -k;
}

typedef struct {
    int32_t x;
    int32_t y;
    int32_t s;
} {{ pf }}_disk_t;
{%- endif %}
{%- if uses_disk64 %}

/* floor(log2 x) for x > 0 (constant time). */
static int {{ pf }}_log2_64(uint64_t x)
{
#if defined(__GNUC__)
    return 63 - __builtin_clzll(x);
#else
    int e = 0;
    if (x >> 32) { x >>= 32; e += 32; }
    if (x >> 16) { x >>= 16; e += 16; }
    if (x >> 8) { x >>= 8; e += 8; }
    if (x >> 4) { x >>= 4; e += 4; }
    if (x >> 2) { x >>= 2; e += 2; }
    if (x >> 1) { e += 1; }
    return e;
#endif
}

/* 1/sqrt(x) for raw x > 0 with fx fraction bits, as a raw value with fo fraction bits, floor
 * (contract, "disklimit", wide): normalize to m = M 2^30, M in [1, 4), seed by linear
 * interpolation, two Newton steps in Q30. The caller guarantees the result fits. */
static int64_t {{ pf }}_rsqrt64(uint64_t x, int fx, int fo)
{
    const int e = {{ pf }}_log2_64(x);
    const int s = ((e - 30 - fx) % 2 == 0) ? e - 30 : e - 31;
    const int64_t m = (int64_t)(s >= 0 ? x >> s : x << -s);
    const int q = s + 30 - fx;
    const int64_t d = m - ((int64_t)1 << 30);
    const int k = (int)(d >> 27);
    const int64_t r = d & (((int64_t)1 << 27) - 1);
    int64_t y = (int64_t){{ pf }}_rsqrt64_seed[k]
        + ((((int64_t){{ pf }}_rsqrt64_seed[k + 1] - {{ pf }}_rsqrt64_seed[k]) * r) >> 27);
    int n, sh;
    for (n = 0; n < 2; n++) {
        const int64_t t = (y * y) >> 30;
        const int64_t u = (m * t) >> 30;
        y = (y * (3 * ((int64_t)1 << 30) - u)) >> 31;
    }
    sh = fo - (30 + q / 2);
    return sh >= 0 ? y * ((int64_t)1 << sh) : (-sh > 62 ? 0 : y >> -sh);
}

/* Limit (x, y) to the disk of radius r, direction kept; s the scale factor in Q30 (contract,
 * "disklimit", wide). sx, sy: shifts to the common scale f; ox, oy: fo - fx, fo - fy; r2 the
 * squared radius with fsq = 2f fraction bits; fw the fraction of 1/|v|; rs = fr + fw - 30;
 * sh = 30 + f - fo. */
static {{ pf }}_disk_t {{ pf }}_disk64(int32_t x, int32_t y, int sx, int sy, int ox, int oy, int64_t r2, int fsq, int fw, int64_t r_raw, int rs, int sh)
{
    const int64_t xf = (int64_t)(x >> sx);
    const int64_t yf = (int64_t)(y >> sy);
    const uint64_t sq = (uint64_t)(xf * xf) + (uint64_t)(yf * yf);
    {{ pf }}_disk_t o;
    int64_t sc;
    if (sq <= (uint64_t)r2) {
        o.x = {{ pf }}_scale(x, ox);
        o.y = {{ pf }}_scale(y, oy);
        o.s = (int32_t)1 << 30;
        return o;
    }
    sc = (r_raw * {{ pf }}_rsqrt64(sq, fsq, fw)) >> rs;
    if (sc > ((int64_t)1 << 30)) {
        sc = (int64_t)1 << 30;
    }
    o.x = (int32_t)((xf * sc) >> sh);
    o.y = (int32_t)((yf * sc) >> sh);
    o.s = (int32_t)sc;
    return o;
}
{%- endif %}
{%- if uses_disk %}

/* floor(log2 x) for x > 0 (constant time). */
static int {{ pf }}_log2(uint32_t x)
{
#if defined(__GNUC__)
    return 31 - __builtin_clz(x);
#else
    int e = 0;
    if (x >> 16) { x >>= 16; e += 16; }
    if (x >> 8) { x >>= 8; e += 8; }
    if (x >> 4) { x >>= 4; e += 4; }
    if (x >> 2) { x >>= 2; e += 2; }
    if (x >> 1) { e += 1; }
    return e;
#endif
}

/* 1/sqrt(sq) ~ y 2^-(15 + h), sq in (0, 2^31): normalize to a mantissa in [2^14, 2^16), seed
 * by linear interpolation, one Newton step (contract, "disklimit"). */
static int32_t {{ pf }}_rsqrt16(uint32_t sq, int *h)
{
    const int e = {{ pf }}_log2(sq);
    const int s = (e % 2 == 0) ? e - 14 : e - 15;
    const int32_t m = (int32_t)(s >= 0 ? sq >> s : sq << -s);
    const int32_t d = m - 16384;
    const int32_t i = d >> 9;
    const int32_t r = d & 511;
    const int32_t s0 = (int32_t){{ pf }}_rsqrt_seed[i];
    const int32_t s1 = (int32_t){{ pf }}_rsqrt_seed[i + 1];
    const int32_t y0 = s0 + (((s1 - s0) * r) >> 9);
    const int32_t t = (y0 * y0) >> 15;
    const int32_t u = (m * t) >> 14;
    *h = 7 + s / 2;
    return (int32_t)(((uint32_t)y0 * (uint32_t)(98304 - u)) >> 16);
}

/* Limit (x, y) to the disk of radius r_raw 2^-fr, direction kept; s the scale factor in Q15
 * (contract, "disklimit"). sx, sy: shifts to the common scale f; ox, oy: fo - fx, fo - fy;
 * ks = fr - f; kr = fr - fo. */
static {{ pf }}_disk_t {{ pf }}_disk(int32_t x, int32_t y, int sx, int sy, int ox, int oy, int32_t r_raw, int ks, int kr)
{
    const int32_t xf = x >> sx;
    const int32_t yf = y >> sy;
    const uint32_t m = (uint32_t)(xf < 0 ? -xf : xf) | (uint32_t)(yf < 0 ? -yf : yf);
    const int e = m < 0x8000u ? 0 : {{ pf }}_log2(m) - 14;
    const int32_t xs = xf >> e;
    const int32_t ys = yf >> e;
    const uint32_t sq = (uint32_t)(xs * xs) + (uint32_t)(ys * ys);
    {{ pf }}_disk_t o;
    int h = 0;
    int32_t z = 0, sc = 32768;
    if (sq != 0u) {
        int sh;
        z = r_raw * {{ pf }}_rsqrt16(sq, &h);
        sh = ks + h + e;
        sc = sh <= 13 ? 32768 : sh >= 31 ? 0 : (z >> sh) > 32768 ? 32768 : (z >> sh);
    }
    if (sc == 32768) {
        /* not limited: the operands in the result format */
        o.x = {{ pf }}_scale(x, ox);
        o.y = {{ pf }}_scale(y, oy);
        o.s = 32768;
        return o;
    }
    o.x = {{ pf }}_scale(xs * (z >> 15), -(kr + h));
    o.y = {{ pf }}_scale(ys * (z >> 15), -(kr + h));
    o.s = sc;
    return o;
}
{%- endif %}

{%- if !frame.is_empty() %}

/* Values of the step that the out-of-line table lookups below read: the cell of each
 * lookup point and the sine and cosine of the harmonics. */
typedef struct {
{%- for m in frame %}
{{ m }}
{%- endfor %}
} {{ pf }}_frame_t;

/* The lookups are kept out of line: each one's loads and products then fit one small
 * function's registers rather than crowd the whole step's. */
#if defined(__GNUC__) || defined(__clang__)
#define {{ pf|upper }}_NOINLINE __attribute__((noinline))
#else
#define {{ pf|upper }}_NOINLINE
#endif
{%- for l in funcs %}
{{ l }}
{%- endfor %}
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
