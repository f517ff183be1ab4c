{{ banner }}
#include <stdint.h>
#include "{{ header_name }}"

// The numeric contract (docs/numeric-contract.md) in HLS C++. Every intermediate fits the
// type it is computed in (pmsmc proved it for every raw input and state value), and every
// product is built from operands of the widths their values need (found from the lowered
// step; converting a value to a width that holds it does not change it), so no multiplier
// is wider than its values. ap_int shifts of negative values are arithmetic (floor).
namespace {

typedef ap_int<8> s8;
typedef ap_int<16> s16;
typedef ap_int<32> s32;
typedef ap_int<64> s64;
typedef ap_uint<16> u16;
typedef ap_uint<32> u32;
typedef ap_uint<64> u64;
{%- if uses_clamp32 %}

s32 clamp32(s32 x, s32 lo, s32 hi)
{
#pragma HLS INLINE
    return x < lo ? lo : x > hi ? hi : x;
}
{%- endif %}
{%- if uses_clamp64 %}

s64 clamp64(s64 x, s64 lo, s64 hi)
{
#pragma HLS INLINE
    return x < lo ? lo : x > hi ? hi : x;
}
{%- endif %}
{%- if uses_trig16 %}

// One of the cosine pair: C16[i] + floor((C16[i+1] - C16[i]) w / 2^15), i the top 8 bits of
// the phase, w the next 15 (contract, "trig", Lerp16). |C16[i+1] - C16[i]| <= 805.
s32 cos16(u32 ph, const int16_t tab[257])
{
#pragma HLS INLINE
    const int i = (ph >> 24).to_int();
    const s32 w = s32(ap_uint<15>(ph >> 9));
    const s32 a = s32(tab[i]);
    const s32 b = s32(tab[i + 1]);
    return s32(a + ((ap_int<11>(b - a) * ap_int<16>(w)) >> 15));
}

// cos and sin of the binary angle ph, 15 fraction bits.
void trig16_pair(u32 ph, s32 &c, s32 &s)
{
#pragma HLS INLINE
{{ trig16_table }}
    c = cos16(ph, {{ trig16_name }});
    s = cos16(u32(ph + u32(0xC0000000u)), {{ trig16_name }});
}
{%- endif %}
{%- if uses_trig32 %}

// cos and sin of the binary angle ph, 30 fraction bits: the nearest of 64 sectors (table in
// Q30) and a Taylor step over the remaining angle (contract, "trig", Taylor32). The widths:
// |l| <= 2^25, |x| < 2^27, 0 <= x2 < 2^23, x4 < 2^14, |x3| < 2^18 (Q31 powers of an angle of
// at most pi/64).
void trig32_pair(u32 ph, s32 &c, s32 &s)
{
#pragma HLS INLINE
{{ trig32_table }}
    // the nearest sector k in 0..64 (64 is sector 0 one turn later) and the angle left
    const ap_uint<7> k = ap_uint<7>((ap_uint<33>(ph) + ap_uint<33>(0x2000000u)) >> 26);
    const ap_int<27> l = ap_int<27>(ap_int<34>(ph) - (ap_int<34>(k) << 26));
    const int i = (k & 63).to_int();
    // the remaining angle in Q31 rad: l pi, K = round(pi 2^29)
    const ap_int<28> x = ap_int<28>((l * ap_int<32>(1686629713)) >> 29);
    const ap_int<25> x2 = ap_int<25>((x * x) >> 31);
    const ap_int<16> x4 = ap_int<16>((x2 * x2) >> 31);
    const ap_int<25> a = ap_int<25>((x2 >> 1) - ((x4 * ap_int<29>(178956971)) >> 32)); // x^2/2 - x^4/24
    const ap_int<20> x3 = ap_int<20>((x * x2) >> 31);
    const ap_int<29> b = ap_int<29>(x - ((x3 * ap_int<31>(715827883)) >> 32)); // x - x^3/6
    const s32 c0 = s32({{ trig32_name }}[2 * i]);
    const s32 s0 = s32({{ trig32_name }}[2 * i + 1]);
    c = s32(c0 - ((c0 * a) >> 31) - ((s0 * b) >> 31));
    s = s32(s0 - ((s0 * a) >> 31) + ((c0 * b) >> 31));
}
{%- endif %}
{%- if uses_disk || uses_disk64 %}

// x * 2^k for k >= 0, floor(x / 2^-k) for k < 0 (|k| <= 30; the result fits).
s32 scale(s32 x, int k)
{
#pragma HLS INLINE
    return k >= 0 ? s32(x << k) : s32(x >> -k);
}

struct disk_t {
    s32 x;
    s32 y;
    s32 s;
};
{%- endif %}
{%- if uses_disk64 %}

// floor(log2 x) for x > 0 (a priority encoder).
int log2_64(u64 x)
{
#pragma HLS INLINE
    int e = 0;
    if ((x >> 32) != 0) { x = x >> 32; e += 32; }
    if ((x >> 16) != 0) { x = x >> 16; e += 16; }
    if ((x >> 8) != 0) { x = x >> 8; e += 8; }
    if ((x >> 4) != 0) { x = x >> 4; e += 4; }
    if ((x >> 2) != 0) { x = x >> 2; e += 2; }
    if ((x >> 1) != 0) { e += 1; }
    return e;
}

// 1/sqrt(x) for raw x > 0 with fx fraction bits, as a raw value with fo fraction bits, floor
// (contract, "disklimit", wide): normalize to m = M 2^30, M in [1, 4), seed by linear
// interpolation, two Newton steps in Q30 (y stays within [2^29, 2^30 + 2^26], u within
// (0, 2^31)). The caller guarantees the result fits.
s64 rsqrt64(u64 x, int fx, int fo)
{
#pragma HLS INLINE
{{ rsqrt64_table }}
    const int e = log2_64(x);
    const int s = ((e - 30 - fx) % 2 == 0) ? e - 30 : e - 31;
    const ap_int<34> m = s >= 0 ? ap_int<34>(x >> s) : ap_int<34>(x << -s);
    const int q = s + 30 - fx;
    const ap_int<34> d = m - ap_int<34>(1 << 30);
    const int k = (d >> 27).to_int();
    const ap_int<28> r = ap_int<28>(d & ap_int<34>((1 << 27) - 1));
    s64 y = s64({{ rsqrt64_name }}[k])
        + s64((ap_int<28>(s64({{ rsqrt64_name }}[k + 1]) - s64({{ rsqrt64_name }}[k])) * r) >> 27);
    for (int n = 0; n < 2; n++) {
#pragma HLS UNROLL
        const s64 t = s64((ap_int<33>(y) * ap_int<33>(y)) >> 30);
        const s64 u = s64((m * ap_int<33>(t)) >> 30);
        y = s64((ap_int<33>(y) * ap_int<35>(s64(3) * s64(1 << 30) - u)) >> 31);
    }
    const int sh = fo - (30 + q / 2);
    return sh >= 0 ? s64(y << sh) : (-sh > 62 ? s64(0) : s64(y >> -sh));
}

// Limit (x, y) to the disk of radius r, direction kept; s the scale factor in Q30 (contract,
// "disklimit", wide). sx, sy: shifts to the common scale f; ox, oy: fo - fx, fo - fy; r2 the
// squared radius with fsq = 2f fraction bits; fw the fraction of 1/|v|; rs = fr + fw - 30;
// sh = 30 + f - fo. The arguments after x and y are constants of the program.
disk_t disk64(s32 x, s32 y, int sx, int sy, int ox, int oy, s64 r2, int fsq, int fw, s64 r_raw, int rs, int sh)
{
#pragma HLS INLINE
    const s32 xf = x >> sx;
    const s32 yf = y >> sy;
    const u64 sq = u64(u64(xf * xf) + u64(yf * yf));
    disk_t o;
    if (sq <= u64(r2)) {
        o.x = scale(x, ox);
        o.y = scale(y, oy);
        o.s = s32(1 << 30);
        return o;
    }
    s64 sc = s64((r_raw * rsqrt64(sq, fsq, fw)) >> rs);
    if (sc > s64(1 << 30)) {
        sc = s64(1 << 30);
    }
    o.x = s32((xf * ap_int<32>(sc)) >> sh);
    o.y = s32((yf * ap_int<32>(sc)) >> sh);
    o.s = s32(sc);
    return o;
}
{%- endif %}
{%- if uses_disk %}

// floor(log2 x) for x > 0 (a priority encoder).
int log2_32(u32 x)
{
#pragma HLS INLINE
    int e = 0;
    if ((x >> 16) != 0) { x = x >> 16; e += 16; }
    if ((x >> 8) != 0) { x = x >> 8; e += 8; }
    if ((x >> 4) != 0) { x = x >> 4; e += 4; }
    if ((x >> 2) != 0) { x = x >> 2; e += 2; }
    if ((x >> 1) != 0) { e += 1; }
    return e;
}

// 1/sqrt(sq) ~ y 2^-(15 + h), sq in (0, 2^31): normalize to a mantissa in [2^14, 2^16), seed
// by linear interpolation, one Newton step (contract, "disklimit"). The last product is
// taken modulo 2^32, as the C's 32-bit unsigned one.
s32 rsqrt16(u32 sq, int &h)
{
#pragma HLS INLINE
{{ rsqrt_table }}
    const int e = log2_32(sq);
    const int s = (e % 2 == 0) ? e - 14 : e - 15;
    const s32 m = s >= 0 ? s32(sq >> s) : s32(sq << -s);
    const s32 d = m - 16384;
    const int i = (d >> 9).to_int();
    const s32 r = d & 511;
    const s32 s0 = s32({{ rsqrt_name }}[i]);
    const s32 s1 = s32({{ rsqrt_name }}[i + 1]);
    const s32 y0 = s32(s0 + ((ap_int<17>(s1 - s0) * ap_int<11>(r)) >> 9));
    const s32 t = s32((ap_int<18>(y0) * ap_int<18>(y0)) >> 15);
    const s32 u = s32((ap_int<18>(m) * ap_int<18>(t)) >> 14);
    h = 7 + s / 2;
    return s32(u32(ap_int<18>(y0) * ap_int<19>(98304 - u)) >> 16);
}

// Limit (x, y) to the disk of radius r_raw 2^-fr, direction kept; s the scale factor in Q15
// (contract, "disklimit"). sx, sy: shifts to the common scale f; ox, oy: fo - fx, fo - fy;
// ks = fr - f; kr = fr - fo. The arguments after x and y are constants of the program.
disk_t disk(s32 x, s32 y, int sx, int sy, int ox, int oy, s32 r_raw, int ks, int kr)
{
#pragma HLS INLINE
    const s32 xf = x >> sx;
    const s32 yf = y >> sy;
    const u32 m = u32(xf < 0 ? s32(-xf) : xf) | u32(yf < 0 ? s32(-yf) : yf);
    const int e = m < 0x8000u ? 0 : log2_32(m) - 14;
    const s32 xs = xf >> e;
    const s32 ys = yf >> e;
    const u32 sq = u32(u32(ap_int<17>(xs) * ap_int<17>(xs)) + u32(ap_int<17>(ys) * ap_int<17>(ys)));
    disk_t o;
    int h = 0;
    s32 z = 0;
    s32 sc = 32768;
    if (sq != 0) {
        z = s32(r_raw * rsqrt16(sq, h));
        const int sh = ks + h + e;
        sc = sh <= 13 ? s32(32768) : sh >= 31 ? s32(0) : (z >> sh) > 32768 ? s32(32768) : s32(z >> sh);
    }
    if (sc == 32768) {
        // not limited: the operands in the result format
        o.x = scale(x, ox);
        o.y = scale(y, oy);
        o.s = 32768;
        return o;
    }
    o.x = scale(s32(ap_int<17>(xs) * ap_int<18>(z >> 15)), -(kr + h));
    o.y = scale(s32(ap_int<17>(ys) * ap_int<18>(z >> 15)), -(kr + h));
    o.s = sc;
    return o;
}
{%- endif %}

} // namespace

void {{ pf }}_reset({{ pf }}_state_t &s)
{
{%- for l in reset %}
{{ l }}
{%- endfor %}
}

// The step ({{ step_role }}).
void {{ pf }}_step(const {{ pf }}_inputs_t &in, const {{ pf }}_state_t &s, {{ pf }}_outputs_t &out, {{ pf }}_state_t &next)
{
{%- for l in step_pragmas %}
{{ l }}
{%- endfor %}
{%- if no_states %}
    (void)s;
    (void)next;
{%- endif %}
{%- for l in body %}
{{ l }}
{%- endfor %}
}

// One axis, its state in registers ({{ top_role }}).
void {{ pf }}_top(const {{ pf }}_inputs_t &in, {{ pf }}_outputs_t &out, bool reset)
{
{%- for l in top_pragmas %}
{{ l }}
{%- endfor %}
    static {{ pf }}_state_t st = {{ reset_init }};
{%- if !no_states %}
#pragma HLS RESET variable=st
{%- endif %}
    if (reset) {
        {{ pf }}_reset(st);
    }
    {{ pf }}_state_t next;
    {{ pf }}_step(in, st, out, next);
    st = next;
}
