/* shared-control device library: the kernels (see sc.h). C99, no dynamic allocation. */
#include <math.h>
#include <string.h>

#include "sc.h"

/* MiniRocket's 84 kernels: the positions (of 9) that carry weight 2, the others -1. */
static const uint8_t sc_kernel_idx[84][3] = {
    {0,1,2},{0,1,3},{0,1,4},{0,1,5},{0,1,6},{0,1,7},{0,1,8},{0,2,3},{0,2,4},{0,2,5},{0,2,6},
    {0,2,7},{0,2,8},{0,3,4},{0,3,5},{0,3,6},{0,3,7},{0,3,8},{0,4,5},{0,4,6},{0,4,7},{0,4,8},
    {0,5,6},{0,5,7},{0,5,8},{0,6,7},{0,6,8},{0,7,8},{1,2,3},{1,2,4},{1,2,5},{1,2,6},{1,2,7},
    {1,2,8},{1,3,4},{1,3,5},{1,3,6},{1,3,7},{1,3,8},{1,4,5},{1,4,6},{1,4,7},{1,4,8},{1,5,6},
    {1,5,7},{1,5,8},{1,6,7},{1,6,8},{1,7,8},{2,3,4},{2,3,5},{2,3,6},{2,3,7},{2,3,8},{2,4,5},
    {2,4,6},{2,4,7},{2,4,8},{2,5,6},{2,5,7},{2,5,8},{2,6,7},{2,6,8},{2,7,8},{3,4,5},{3,4,6},
    {3,4,7},{3,4,8},{3,5,6},{3,5,7},{3,5,8},{3,6,7},{3,6,8},{3,7,8},{4,5,6},{4,5,7},{4,5,8},
    {4,6,7},{4,6,8},{4,7,8},{5,6,7},{5,6,8},{5,7,8},{6,7,8}};

static int32_t popcount32(uint32_t v)
{
    v = v - ((v >> 1) & 0x55555555u);
    v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
    v = (v + (v >> 4)) & 0x0F0F0F0Fu;
    return (int32_t)((v * 0x01010101u) >> 24);
}

/* A carry-save adder of three words: per bit, h gets the carry and l the sum bit. */
#define SC_CSA(h, l, a, b, c)                                                              \
    do {                                                                                   \
        const uint32_t u_ = (a) ^ (b), c_ = (c);                                           \
        h = ((a) & (b)) | (u_ & c_);                                                       \
        l = u_ ^ c_;                                                                       \
    } while (0)
#define SC_X(i) (a[w + (i)] ^ b[w + (i)])

/* The Cortex-M4 has no popcount instruction: the bits of eight words at a time go through
 * a tree of carry-save adders (Harley and Seal) into words of weight 1, 2, 4 and 8, so that
 * only the weight-8 word of each eight is counted (SWAR steps) and the others once at the
 * end: about nine instructions a word instead of fifteen. */
int32_t sc_hamming(const uint32_t *a, const uint32_t *b, int32_t n_words)
{
    uint32_t ones = 0u, twos = 0u, fours = 0u, eights, t2a, t2b, t4a, t4b;
    int32_t d = 0, w;
    for (w = 0; w + 8 <= n_words; w += 8) {
        SC_CSA(t2a, ones, ones, SC_X(0), SC_X(1));
        SC_CSA(t2b, ones, ones, SC_X(2), SC_X(3));
        SC_CSA(t4a, twos, twos, t2a, t2b);
        SC_CSA(t2a, ones, ones, SC_X(4), SC_X(5));
        SC_CSA(t2b, ones, ones, SC_X(6), SC_X(7));
        SC_CSA(t4b, twos, twos, t2a, t2b);
        SC_CSA(eights, fours, fours, t4a, t4b);
        d += popcount32(eights);
    }
    d = 8 * d + 4 * popcount32(fours) + 2 * popcount32(twos) + popcount32(ones);
    for (; w < n_words; ++w) d += popcount32(SC_X(0));
    return d;
}
#undef SC_X

int32_t sc_state_bytes(void) { return (int32_t)sizeof(sc_state); }

#if SC_N_NGRAMS <= 255
/* A nibble's bits as four bytes of 0 or 1 (bit k in byte k of memory, whatever the
 * machine's byte order: the counts are added through the same byte layout). */
static const uint8_t sc_nibble_bytes[16][4] = {
    {0,0,0,0},{1,0,0,0},{0,1,0,0},{1,1,0,0},{0,0,1,0},{1,0,1,0},{0,1,1,0},{1,1,1,0},
    {0,0,0,1},{1,0,0,1},{0,1,0,1},{1,1,0,1},{0,0,1,1},{1,0,1,1},{0,1,1,1},{1,1,1,1}};
#endif

/* ------------------------------------------------------------------ HDC encoding */

/* Cyclic rotation by one bit over exactly `dim` bits of `nw` words (dst != src). */
static void rho(const uint32_t *src, uint32_t *dst, int32_t dim, int32_t nw)
{
    int32_t top = (dim - 1) >> 5, w;
    uint32_t wrap = (src[top] >> ((dim - 1) & 31)) & 1u;
    for (w = nw - 1; w > 0; --w) dst[w] = (src[w] << 1) | (src[w - 1] >> 31);
    dst[0] = (src[0] << 1) | wrap;
    if ((dim & 31) != 0) dst[top] &= (1u << (dim & 31)) - 1u;
    for (w = top + 1; w < nw; ++w) dst[w] = 0;
}

/* Bit-sliced carry-save counters: level k holds an accumulator word per hypervector word
 * (acc, bit k of each bit position's count) and at most one buffered row (buf) of weight 2^k.
 * A row arriving at a level with a buffered one goes through a full adder whose carry moves
 * to level k + 1, so each row costs about two full adds whatever the data (a binary counter
 * of rows); planes_finish resolves the buffers into a plain binary count. */
static void planes_clear(sc_state *s)
{
    memset(s->u.hv.planes, 0, sizeof s->u.hv.planes);
    memset(s->full, 0, sizeof s->full);
}

static void planes_push_at(sc_state *s, const uint32_t *x, int32_t k)
{
    int32_t w;
    uint32_t *cy = s->tmp[1];
    if (!s->full[k]) {
        memcpy(s->u.hv.buf[k], x, sizeof(uint32_t) * SC_NW);
        s->full[k] = 1;
        return;
    }
    for (w = 0; w < SC_NW; ++w) {
        uint32_t a = s->u.hv.planes[k][w], b = s->u.hv.buf[k][w], c = x[w], t = a ^ b;
        s->u.hv.planes[k][w] = t ^ c;
        cy[w] = (a & b) | (c & t);
    }
    s->full[k] = 0;
    for (++k; k < SC_PLANES; ++k) {
        if (!s->full[k]) {
            memcpy(s->u.hv.buf[k], cy, sizeof(uint32_t) * SC_NW);
            s->full[k] = 1;
            return;
        }
        for (w = 0; w < SC_NW; ++w) {
            uint32_t a = s->u.hv.planes[k][w], b = s->u.hv.buf[k][w], c = cy[w], t = a ^ b;
            s->u.hv.planes[k][w] = t ^ c;
            cy[w] = (a & b) | (c & t);
        }
        s->full[k] = 0;
    }
}

/* Add q (>= 0) times the vector v: once at every level where q has a 1 bit. */
static void planes_add(sc_state *s, const uint32_t *v, uint32_t q)
{
    int32_t k;
    for (k = 0; q != 0u; ++k, q >>= 1)
        if (q & 1u) planes_push_at(s, v, k);
}

static void planes_finish(sc_state *s)
{
    int32_t k, w;
    uint32_t *cy = s->tmp[1];
    memset(cy, 0, sizeof(uint32_t) * SC_NW);
    for (k = 0; k < SC_PLANES; ++k) {
        for (w = 0; w < SC_NW; ++w) {
            uint32_t a = s->u.hv.planes[k][w], c = cy[w];
            if (s->full[k]) {
                uint32_t b = s->u.hv.buf[k][w], t = a ^ b;
                s->u.hv.planes[k][w] = t ^ c;
                cy[w] = (a & b) | (c & t);
            } else {
                s->u.hv.planes[k][w] = a ^ c;
                cy[w] = a & c;
            }
        }
    }
}

/* out = bits whose count c (binary, bit p in plane p of np) has 2c > total, and the tie
 * bits where 2c == total (total < 2^(np + 1)). */
static void count_threshold(const uint32_t (*pl)[SC_NW], int32_t np, int32_t total,
                            const uint32_t *tie, uint32_t *out)
{
    int32_t w, p, k = total >> 1, even = !(total & 1);
    for (w = 0; w < SC_NW; ++w) {
        uint32_t gt = 0u, eq = 0xFFFFFFFFu;
        for (p = np - 1; p >= 0; --p) {
            uint32_t pw = pl[p][w];
            if ((k >> p) & 1) eq &= pw;
            else { gt |= eq & pw; eq &= ~pw; }
        }
        out[w] = even ? (gt | (eq & tie[w])) : gt;
    }
    if (SC_DIM & 31) out[SC_NW - 1] &= (1u << (SC_DIM & 31)) - 1u;
}

static void planes_threshold(sc_state *s, int32_t total, const uint32_t *tie, uint32_t *out)
{
    planes_finish(s);
    count_threshold((const uint32_t (*)[SC_NW])s->u.hv.planes, SC_PLANES, total, tie, out);
}

/* The level of EMG value v: floor(clip((v - low) * inv_span, 0, 1) * top + 0.5), as Python,
 * with the clip decided on the bits of f (for f >= 0 the order of doubles is that of their
 * bits; f < 0, -0.0 included, gives level 0 as the clip does) and the floor as a truncation
 * (f * top + 0.5 >= 0.5): two soft-double compares and floor fewer per channel on the
 * Cortex-M4, the same level. */
static int32_t level_fast(double v, double low, double inv_span, int32_t top)
{
    double f = (v - low) * inv_span;
    uint64_t u;
    memcpy(&u, &f, sizeof u);
    if (u >> 63) return 0;
    if (u >= UINT64_C(0x3FF0000000000000)) return top;  /* f >= 1.0 (f == 1.0: top too) */
    return (int32_t)(f * (double)top + 0.5);
}

#if SC_ENCODER == 0
#if SC_WB_WIDE
#define SC_WB_SIGN 31
#else
#define SC_WB_SIGN 15
#endif
/* One dimension's biased sum u = bias + 2 S + tie over its pattern row p (one index per
 * block; the first six written out, the compiler keeps the ones that exist; a macro, so
 * that the 32 dimensions of a word are one straight run of loads and adds). */
#define SC_WB_T(p, k) (SC_WB_BLOCKS > (k) ? (uint32_t)t[(p)[SC_WB_BLOCKS > (k) ? (k) : 0]] : 0u)
#define SC_WB_SUM(p) (SC_WB_T(p, 0) + SC_WB_T(p, 1) + SC_WB_T(p, 2) + SC_WB_T(p, 3)      \
                      + SC_WB_T(p, 4) + SC_WB_T(p, 5) + wb_rest(t, p))

/* The blocks beyond the sixth (more than 61 inputs; none for 59 channels). */
static uint32_t wb_rest(const sc_wsum_t *t, const uint16_t *p)
{
    uint32_t u = 0u;
    int32_t b;
    for (b = 6; b < SC_WB_BLOCKS; ++b) u += t[p[b]];
    return u;
}

/* The weighted spatial vector: per dimension the sum S of the levels of the channels whose
 * vector has the bit set (and the anchor's weight where its vector has), thresholded as
 * Python's bundle (2 S > total, the tie vector where 2 S == total: u = 2 S + tie > total).
 * The sums are exact integers, so any order gives them: per block of inputs (the channels,
 * the anchor, the tie vector with weight 1 against the others' doubled levels) the frame's
 * subset sums (s->wsum; block 0's carry the bias 2^SC_WB_SIGN - 1 - total), then per
 * dimension one look-up per block (sc_spatial_pattern) and their sum, whose bit SC_WB_SIGN
 * is the dimension's bit: no compare, and no tie word to shift. */
void sc_encode_frame(sc_state *s, const double *emg, uint32_t *out)
{
    int32_t j, b, k, w, total = 0;
    const int32_t top = SC_N_LEVELS - 1;
    uint32_t q2[SC_WB_BLOCKS * SC_WB_BITS + 1];
    const uint16_t *pat = sc_spatial_pattern[0];
    const sc_wsum_t *t = s->wsum;
    for (j = 0; j < SC_WB_BLOCKS * SC_WB_BITS + 1; ++j) q2[j] = 0u;
    for (j = 0; j < SC_N_CH; ++j) {
        double v = emg[j];
        int32_t q;
        if (SC_USE_MISSING && v == SC_MISSING) continue;
        q = level_fast(v, sc_channel_low[j], sc_inv_span[j], top);
        q2[j] = 2u * (uint32_t)q;
        total += q;
    }
    q2[SC_N_CH] = 2u * (uint32_t)SC_ANCHOR_Q;
    q2[SC_N_CH + 1] = 1u;
    total += SC_ANCHOR_Q;
    for (b = 0; b < SC_WB_BLOCKS; ++b) {
        sc_wsum_t *tb = s->wsum + (b << SC_WB_BITS);
        const uint32_t *qb = q2 + SC_WB_BITS * b;
        const int32_t nbits = b == SC_WB_BLOCKS - 1 ? SC_WB_LAST : SC_WB_BITS;
        tb[0] = (sc_wsum_t)(b == 0 ? (UINT32_C(1) << SC_WB_SIGN) - 1u - (uint32_t)total : 0u);
        tb[1] = (sc_wsum_t)(tb[0] + qb[0]);
        for (k = 1; k < nbits; ++k) {
            const int32_t h = 1 << k;
#if SC_WB_WIDE
            for (j = 0; j < h; ++j) tb[h + j] = tb[j] + qb[k];
#else
            /* two entries per 32-bit add: no entry exceeds 65535, so no half carries */
            const uint32_t v2 = qb[k] * 0x00010001u;
            for (j = 0; j < h; j += 2) {
                uint32_t x;
                memcpy(&x, tb + j, 4);
                x += v2;
                memcpy(tb + h + j, &x, 4);
            }
#endif
        }
    }
    for (w = 0; w < SC_NW; ++w, pat += 32 * SC_WB_BLOCKS) {
        uint32_t gt = 0u;
#define SC_WB_DIM(i) gt |= (SC_WB_SUM(pat + (i) * SC_WB_BLOCKS) >> SC_WB_SIGN) << (i)
#define SC_WB_DIM4(i) SC_WB_DIM(i); SC_WB_DIM(i + 1); SC_WB_DIM(i + 2); SC_WB_DIM(i + 3)
        SC_WB_DIM4(0); SC_WB_DIM4(4); SC_WB_DIM4(8); SC_WB_DIM4(12);
        SC_WB_DIM4(16); SC_WB_DIM4(20); SC_WB_DIM4(24); SC_WB_DIM4(28);
#undef SC_WB_DIM4
#undef SC_WB_DIM
        out[w] = gt;
    }
    if (SC_DIM & 31) out[SC_NW - 1] &= (1u << (SC_DIM & 31)) - 1u;
}
#else
/* The level encoder: the majority of channel ^ level vectors (bit-sliced counters). */
void sc_encode_frame(sc_state *s, const double *emg, uint32_t *out)
{
    int32_t j, w, total = 0;
    const int32_t top = SC_N_LEVELS - 1;
    planes_clear(s);
    for (j = 0; j < SC_N_CH; ++j) {
        double v = emg[j];
        int32_t q;
        if (SC_USE_MISSING && v == SC_MISSING) continue;
        q = level_fast(v, sc_channel_low[j], sc_inv_span[j], top);
        for (w = 0; w < SC_NW; ++w) s->tmp[1][w] = sc_channel_vectors[j][w] ^ sc_level_vectors[q][w];
        planes_add(s, s->tmp[1], 1u);
        total += 1;
    }
    planes_threshold(s, total, sc_spatial_tie, out);
}
#endif

/* The n-gram of the n spatial vectors of frames f0 .. f0 + n - 1 (all still in the ring). */
static void ngram_of(sc_state *s, int32_t f0, int32_t n, uint32_t *out)
{
    int32_t j, w;
    memcpy(out, s->spatial[f0 % SC_SPATIAL_RING], sizeof(uint32_t) * SC_NW);
    for (j = 1; j < n; ++j) {
        const uint32_t *sp = s->spatial[(f0 + j) % SC_SPATIAL_RING];
        rho(out, s->tmp[1], SC_DIM, SC_NW);
        for (w = 0; w < SC_NW; ++w) out[w] = s->tmp[1][w] ^ sp[w];
    }
}

/* The n-gram of frames k .. k + n - 1 from the one of k - 1 .. k + n - 2 (prev): rho(prev)
 * ^ rho^n(spatial of k - 1) ^ spatial of k + n - 1 (XOR, so the same words as ngram_of);
 * for a dimension of whole words, where rotating by n bits is one shift pair a word. */
static void ngram_next(sc_state *s, int32_t k, int32_t n, const uint32_t *prev, uint32_t *out)
{
    const uint32_t *old = s->spatial[(k - 1) % SC_SPATIAL_RING];
    const uint32_t *nw = s->spatial[(k + n - 1) % SC_SPATIAL_RING];
    uint32_t pc = prev[SC_NW - 1] >> 31, oc = old[SC_NW - 1] >> (32 - n);
    int32_t w;
    for (w = 0; w < SC_NW; ++w) {
        const uint32_t p = prev[w], o = old[w];
        out[w] = ((p << 1) | pc) ^ ((o << n) | oc) ^ nw[w];
        pc = p >> 31;
        oc = o >> (32 - n);
    }
}

/* Whether every value is finite: the exponent bits of a double are not all ones (integer
 * work, no soft-float call on the Cortex-M4). */
static int finite3(const double *x, int32_t n)
{
    int32_t i;
    for (i = 0; i < n; ++i) {
        uint64_t u;
        memcpy(&u, &x[i], sizeof u);
        if (((u >> 52) & 0x7FFu) == 0x7FFu) return 0;
    }
    return 1;
}

/* The change watch's counts (s->wplanes, bit-sliced) of its newest n-grams: the n-gram k
 * (s->tmp[0]) comes in and the one that leaves its span goes out (still in the ring, whose
 * slot k % SC_N_NGRAMS is overwritten after this): per bit a binary +1, -1 or 0. */
#define SC_WATCH_GRAMS (SC_WATCH_FRAMES - SC_NGRAM + 1)
static void watch_slide(sc_state *s, int32_t k)
{
    const uint32_t *in = s->tmp[0];
    const uint32_t *out = k >= SC_WATCH_GRAMS ? s->grams[(k - SC_WATCH_GRAMS) % SC_N_NGRAMS] : 0;
    int32_t w, p;
    for (w = 0; w < SC_NW; ++w) {
        const uint32_t o = out ? out[w] : 0u;
        uint32_t up = in[w] & ~o, dn = o & ~in[w];
        for (p = 0; p < SC_WATCH_PLANES && (up | dn); ++p) {
            const uint32_t x = s->wplanes[p][w];
            s->wplanes[p][w] = x ^ up ^ dn;  /* up and dn never share a bit */
            up &= x;
            dn &= ~x;
        }
    }
}

int sc_emg_push(sc_state *s, const double *emg)
{
    int32_t f, k, g, w, b;
    if (!finite3(emg, SC_N_CH)) return SC_E_NONFINITE;
    f = s->n_emg;
    sc_encode_frame(s, emg, s->spatial[f % SC_SPATIAL_RING]);
    s->n_emg = f + 1;
    if (s->n_emg < SC_NGRAM) return SC_OK;
    k = s->n_emg - SC_NGRAM;               /* this n-gram's index since the reset */
    g = k % SC_N_NGRAMS;
    if (k >= 1 && (SC_DIM & 31) == 0 && SC_NGRAM >= 2 && SC_NGRAM < 32)
        ngram_next(s, k, SC_NGRAM, s->grams[(k - 1) % SC_N_NGRAMS], s->tmp[0]);
    else
        ngram_of(s, k, SC_NGRAM, s->tmp[0]);
    if (SC_WATCH_FRAMES > 0) watch_slide(s, k);
    for (w = 0; w < SC_NW; ++w) {
        uint32_t xn = s->tmp[0][w], old = k >= SC_N_NGRAMS ? s->grams[g][w] : 0u;
        uint32_t up = xn & ~old, dn = old & ~xn;  /* the counts that go up, and down, by one */
        sc_count_t *c = s->counts + (w << 5);
        if (w == SC_NW - 1 && (SC_DIM & 31)) {
            up &= (1u << (SC_DIM & 31)) - 1u;
            dn &= (1u << (SC_DIM & 31)) - 1u;
        }
#if SC_N_NGRAMS <= 255
        /* four byte counts at once, a nibble of up and dn spread to one 0/1 per byte: no
         * byte carries into the next (a count is at most SC_N_NGRAMS - 1 before it goes up)
         * or borrows (one that goes down counts the n-gram leaving) */
        for (b = 0; b < 32; b += 4, up >>= 4, dn >>= 4) {
            uint32_t cw, inc, dec;
            memcpy(&cw, c + b, 4);
            memcpy(&inc, sc_nibble_bytes[up & 15u], 4);
            memcpy(&dec, sc_nibble_bytes[dn & 15u], 4);
            cw = cw + inc - dec;
            memcpy(c + b, &cw, 4);
        }
#else
        up |= dn;  /* the bits that differ: one count moves per set bit */
        while (up) {
            b = __builtin_ctz(up);
            up &= up - 1u;
            c[b] = (sc_count_t)((xn >> b) & 1u ? c[b] + 1 : c[b] - 1);
        }
#endif
    }
    memcpy(s->grams[g], s->tmp[0], sizeof(uint32_t) * SC_NW);
    return SC_OK;
}

int sc_adl_vector(const sc_state *s, uint32_t *out)
{
    int32_t m = s->n_emg - SC_NGRAM + 1, w, b;
    if (m < 1) return SC_E_NOT_READY;
    if (m > SC_N_NGRAMS) m = SC_N_NGRAMS;
#if SC_N_NGRAMS <= 255
    {
        /* four byte counts at once: the bit is set where c + tie' >= m / 2 + 1 (tie' the
         * tie bit where m is even: 2 c > m, or 2 c == m and the tie bit), i.e. where bit 7
         * of c + tie' + 128 - (m / 2 + 1) is, which no byte carries out of (c <= m <= 255);
         * the four bits 7 gathered by one multiply, which reads the bytes of a word in
         * little-endian order (else the loop below) */
        const uint32_t one = 1u, t1 = (uint32_t)(m / 2 + 1), bias = (128u - t1) * 0x01010101u;
        const uint32_t even = (m & 1) ? 0u : 0xFFFFFFFFu;
        uint8_t low;
        memcpy(&low, &one, 1);
        if (low) {
            for (w = 0; w < SC_NW; ++w) {
                const sc_count_t *c = s->counts + (w << 5);
                uint32_t x = 0u, tie = sc_window_tie[w] & even;
                for (b = 0; b < 32; b += 4, tie >>= 4) {
                    uint32_t cw, tw;
                    memcpy(&cw, c + b, 4);
                    memcpy(&tw, sc_nibble_bytes[tie & 15u], 4);
                    cw = ((cw + tw + bias) >> 7) & 0x01010101u;
                    x |= ((cw * 0x10204080u) >> 28) << b;
                }
                out[w] = x;
            }
            if (SC_DIM & 31) out[SC_NW - 1] &= (1u << (SC_DIM & 31)) - 1u;
            return SC_OK;
        }
    }
#endif
    for (w = 0; w < SC_NW; ++w) {
        uint32_t x = 0;
        int32_t base = w << 5;
        for (b = 0; b < 32 && base + b < SC_DIM; ++b) {
            int32_t c2 = 2 * (int32_t)s->counts[base + b];
            if (c2 > m || (c2 == m && ((sc_window_tie[w] >> b) & 1u))) x |= 1u << b;
        }
        out[w] = x;
    }
    return SC_OK;
}

/* Distances of the window vector v to every prototype and the best of each ADL; the best ADL. */
static int32_t adl_of_vector(const uint32_t *v, int32_t *proto_dist, int32_t *adl_dist)
{
    int32_t p, a, best = -1;
    int32_t mins[SC_N_ADL];
    for (a = 0; a < SC_N_ADL; ++a) mins[a] = SC_DIM + 1;
    for (p = 0; p < SC_N_PROTO; ++p) {
        int32_t d = sc_proto_present[p] ? sc_hamming(v, sc_protos[p], SC_NW) : SC_DIM;
        if (proto_dist) proto_dist[p] = d;
        if (d < mins[sc_proto_adl[p]]) mins[sc_proto_adl[p]] = d;
    }
    for (a = 0; a < SC_N_ADL; ++a) {
        if (adl_dist) adl_dist[a] = mins[a];
        if (best < 0 || mins[a] < mins[best]) best = a;
    }
    return best;
}

/* The ADL probabilities of per-ADL best distances: the softmax of similarity / temperature. */
static void adl_softmax(const int32_t *d, double *proba)
{
    int32_t a;
    double zmax = -1e300, tot = 0.0;
    for (a = 0; a < SC_N_ADL; ++a) {
        proba[a] = (1.0 - (double)d[a] / (double)SC_DIM) / SC_ADL_TEMPERATURE;
        if (proba[a] > zmax) zmax = proba[a];
    }
    /* expf, as the MiniRocket posteriors' (exp is software on the Cortex-M4) */
    for (a = 0; a < SC_N_ADL; ++a) {
        proba[a] = (double)expf((float)(proba[a] - zmax));
        tot += proba[a];
    }
    for (a = 0; a < SC_N_ADL; ++a) proba[a] /= tot;
}

int sc_adl_distances(sc_state *s, int32_t *proto_dist, int32_t *adl_dist)
{
    int r = sc_adl_vector(s, s->tmp[0]);
    if (r != SC_OK) return r;
    return adl_of_vector(s->tmp[0], proto_dist, adl_dist);
}

int sc_adl_proba(sc_state *s, double *proba)
{
    int32_t d[SC_N_ADL];
    int r = sc_adl_distances(s, 0, d);
    if (r < 0) return r;
    adl_softmax(d, proba);
    return r;
}

int sc_indicator(sc_state *s, int32_t adl, int32_t *dist, double *p_last)
{
    int32_t k, m, f0, i, p, lo, hi;
    if (adl < 0 || adl >= SC_N_ADL) return SC_E_RANGE;
    lo = sc_ind_start[adl];
    hi = sc_ind_start[adl + 1];
    if (p_last)
        for (i = 0; i < sc_n_subtasks[adl]; ++i) p_last[i] = 0.0;
    if (lo == hi) return SC_OK;
    k = s->n_emg < SC_IND_FRAMES ? s->n_emg : SC_IND_FRAMES;
    if (k < SC_IND_NGRAM || s->n_emg < SC_EMG_MIN_FRAMES) return SC_E_NOT_READY;
    m = k - SC_IND_NGRAM + 1;
    f0 = s->n_emg - k;
    planes_clear(s);
    for (i = 0; i < m; ++i) {
        ngram_of(s, f0 + i, SC_IND_NGRAM, s->tmp[0]);
        planes_add(s, s->tmp[0], 1u);
    }
    planes_threshold(s, m, sc_window_tie, s->tmp[0]);
    for (p = lo; p < hi; ++p) {
        int32_t d = sc_ind_present[p] ? sc_hamming(s->tmp[0], sc_ind_protos[p], SC_NW) : SC_DIM;
        if (dist) dist[p - lo] = d;
    }
    if (p_last) {
        /* per sub-task: softmax mass of its "last repetition" prototype among its own two */
        for (i = 0; i < sc_n_subtasks[adl]; ++i) {
            double zmax = -1e300, num = 0.0, den = 0.0;
            int any = 0;
            for (p = lo; p < hi; ++p) {
                double z;
                if (sc_ind_sub[p] != i) continue;
                z = (sc_ind_present[p] ? 1.0 - (double)sc_hamming(s->tmp[0], sc_ind_protos[p], SC_NW) / (double)SC_DIM : 0.0) / SC_IND_TEMPERATURE;
                if (z > zmax) zmax = z;
                any = 1;
            }
            if (!any) continue;
            for (p = lo; p < hi; ++p) {
                double e;
                if (sc_ind_sub[p] != i) continue;
                e = exp((sc_ind_present[p] ? 1.0 - (double)sc_hamming(s->tmp[0], sc_ind_protos[p], SC_NW) / (double)SC_DIM : 0.0) / SC_IND_TEMPERATURE - zmax);
                den += e;
                if (sc_ind_last[p]) num += e;
            }
            p_last[i] = num / den;
        }
    }
    return SC_OK;
}

/* ------------------------------------------------------------------ MiniRocket + ridge */

/* The derived channels of a window (axes x n, row-major) as float32, groups in model order. */
static void derive(sc_state *s, const sc_rocket_model *m, const double *win, int32_t n)
{
    int32_t g, a, t;
    for (g = 0; g < m->n_groups; ++g) {
        for (a = 0; a < m->n_axes; ++a) {
            const double *x = win + a * n;
            float *o = s->x[g * m->n_axes + a];
            if (m->groups[g] == 0) {
                for (t = 0; t < n; ++t) o[t] = (float)x[t];
            } else if (m->groups[g] == 2) {
                o[0] = 0.0f;
                for (t = 1; t < n; ++t) o[t] = (float)(x[t] - x[t - 1]);
            } else {
                /* causal moving std over std_frames, from running sums as Python */
                double *c1 = s->cum[0], *c2 = s->cum[1];
                c1[0] = c2[0] = 0.0;
                for (t = 0; t < n; ++t) {
                    c1[t + 1] = c1[t] + x[t];
                    c2[t + 1] = c2[t] + x[t] * x[t];
                }
                for (t = 0; t < n; ++t) {
                    int32_t hi = t + 1, lo = hi - m->std_frames;
                    double s1, s2, cnt, var;
                    if (lo < 0) lo = 0;
                    cnt = (double)(hi - lo);
                    s1 = c1[hi] - c1[lo];
                    s2 = c2[hi] - c2[lo];
                    var = s2 / cnt - (s1 / cnt) * (s1 / cnt);
                    if (var < 0.0) var = 0.0;
                    o[t] = (float)sqrt(var);
                }
            }
        }
    }
}

/* A position's convolution output C = sum over the combination's channels of
 * ((alpha + G0) + G1) + G2, in the order of the whole-window kernel above (so bit-identical):
 * alpha = -x[p] + the -x of the taps at -4d .. -d, then +d .. +4d; G = 3x at the kernel's
 * three weight-2 taps, 0 outside the window. prep_* fill, per input channel, alpha and the
 * nine 3x values (0.0f for a tap outside). */
typedef struct {
    float alpha[SC_MAX_IN];
    float g3[SC_MAX_IN][9];
} sc_taps;

/* The zr column of a model's input channel (its group's code, then the axis). */
static int32_t zr_col(const sc_rocket_model *m, int32_t ch)
{
    return m->groups[ch / m->n_axes] * 3 + ch % m->n_axes;
}

/* Taps of the position centred on stream frame c (every tap inside: the stream's values). */
static void prep_stream(const sc_state *s, const sc_rocket_model *m, int32_t c, int32_t d,
                        sc_taps *tp)
{
    int32_t ch, g;
    for (ch = 0; ch < m->n_in; ++ch) {
        const int32_t col = zr_col(m, ch);
        float v[9], a;
        for (g = 0; g < 9; ++g) v[g] = s->zr[(c + (g - 4) * d) % SC_ACC_RING][col];
        a = -v[4];
        for (g = 4; g >= 1; --g) a = a + -v[4 - g];
        for (g = 1; g <= 4; ++g) a = a + -v[4 + g];
        tp->alpha[ch] = a;
        for (g = 0; g < 9; ++g) tp->g3[ch][g] = 3.0f * v[g];
    }
}

/* Taps of window position p of the window's own derived channels s->x (n frames). */
static void prep_window(const sc_state *s, const sc_rocket_model *m, int32_t p, int32_t d,
                        int32_t n, sc_taps *tp)
{
    int32_t ch, g;
    for (ch = 0; ch < m->n_in; ++ch) {
        const float *x = s->x[ch];
        float a = -x[p];
        for (g = 4; g >= 1; --g) if (p - g * d >= 0) a = a + -x[p - g * d];
        for (g = 1; g <= 4; ++g) if (p + g * d < n) a = a + -x[p + g * d];
        tp->alpha[ch] = a;
        for (g = 0; g < 9; ++g) {
            int32_t t = p + (g - 4) * d;
            tp->g3[ch][g] = t >= 0 && t < n ? 3.0f * x[t] : 0.0f;
        }
    }
}

static float conv_of(const sc_taps *tp, const int32_t *chs, int32_t nc, int32_t k)
{
    const int32_t i0 = sc_kernel_idx[k][0], i1 = sc_kernel_idx[k][1], i2 = sc_kernel_idx[k][2];
    int32_t ch;
    float c = 0.0f;
    for (ch = 0; ch < nc; ++ch) {
        const int32_t q = chs[ch];
        float v = ((tp->alpha[q] + tp->g3[q][i0]) + tp->g3[q][i1]) + tp->g3[q][i2];
        c = ch == 0 ? v : c + v;
    }
    return c;
}

/* Counts in s->fixed to features: float32(cnt / len) as numpy's mean gives it (a float32
 * division of these small integers rounds the same, checked for every len <= 4096), kept as
 * the exact integer F of F 2^-30 for the linear map. */
static void counts_to_features(sc_state *s, const sc_rocket_model *m, int32_t n,
                               float *features)
{
    int32_t j, k, f, fstart = 0;
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j], nf = m->nfpd[j];
        for (k = 0; k < 84; ++k) {
            const int32_t len = ((j % 2) + k) % 2 == 0 ? n : n - 8 * d;
            for (f = fstart; f < fstart + nf; ++f) {
                float v = (float)s->fixed[f] / (float)len;
                s->fixed[f] = (int32_t)(v * 1073741824.0f);
                if (features) features[f] = v;
            }
            fstart += nf;
        }
    }
}

/* The window's derived channels s->x (n frames) times 3, padded with 0 for the taps of
 * dilations up to SC_MAX_DIL beyond either end (what prep_window gives such a tap). */
#define SC_XPAD (4 * SC_MAX_DIL)
static void block_prep(sc_state *s, const sc_rocket_model *m, int32_t n)
{
    int32_t ch, t;
    for (ch = 0; ch < m->n_in; ++ch) {
        float *x3 = s->u.mr.x3[ch];
        for (t = 0; t < SC_XPAD; ++t) x3[t] = x3[SC_XPAD + n + t] = 0.0f;
        for (t = 0; t < n; ++t) x3[SC_XPAD + t] = 3.0f * s->x[ch][t];
    }
}

/* Adds to s->fixed, for every kernel of dilation j, how many of the positions pa <= p < pb
 * in its range [lo, hi) have an output above each of its biases. The outputs are those of
 * prep_window and conv_of, the same additions in the same order, but a kernel at a time
 * over the block of positions (so that the compiler can compute positions side by side);
 * needs block_prep. cs, fs: each kernel's first combination index and feature. */
static void block_counts(sc_state *s, const sc_rocket_model *m, int32_t j, int32_t n,
                         int32_t pa, int32_t pb, const int32_t *cs, const int32_t *fs,
                         const int32_t *lo, const int32_t *hi)
{
    const int32_t d = m->dil[j], nf = m->nfpd[j];
    const int32_t *ncpc = m->ncpc + j * 84;
    float *out = s->u.mr.out;
    int32_t ch, p, g, kk, f;
    if (pa >= pb) return;
    for (ch = 0; ch < m->n_in; ++ch) {  /* alpha, as prep_window */
        const float *x = s->x[ch];
        float *al = s->u.mr.alpha[ch];
        for (p = pa; p < pb; ++p) {
            float a = -x[p];
            for (g = 4; g >= 1; --g) if (p - g * d >= 0) a = a + -x[p - g * d];
            for (g = 1; g <= 4; ++g) if (p + g * d < n) a = a + -x[p + g * d];
            al[p] = a;
        }
    }
    for (kk = 0; kk < 84; ++kk) {
        const int32_t a = pa > lo[kk] ? pa : lo[kk], b = pb < hi[kk] ? pb : hi[kk];
        const int32_t o0 = SC_XPAD + (sc_kernel_idx[kk][0] - 4) * d;
        const int32_t o1 = SC_XPAD + (sc_kernel_idx[kk][1] - 4) * d;
        const int32_t o2 = SC_XPAD + (sc_kernel_idx[kk][2] - 4) * d;
        const int32_t *chs = m->cidx + cs[kk];
        if (a >= b) continue;
        for (ch = 0; ch < ncpc[kk]; ++ch) {
            const float *al = s->u.mr.alpha[chs[ch]], *x3 = s->u.mr.x3[chs[ch]];
            if (ch == 0)
                for (p = a; p < b; ++p) out[p] = ((al[p] + x3[p + o0]) + x3[p + o1]) + x3[p + o2];
            else
                for (p = a; p < b; ++p)
                    out[p] = out[p] + (((al[p] + x3[p + o0]) + x3[p + o1]) + x3[p + o2]);
        }
        for (f = fs[kk]; f < fs[kk] + nf; ++f) {
            const float bias = m->bias[f];
            int32_t c = 0;
            for (p = a; p < b; ++p) c += out[p] > bias;
            s->fixed[f] += c;
        }
    }
}

/* MiniRocket features of one window into s->fixed (and `features`, when given): every
 * position of every (dilation, kernel), its output compared with the kernel's biases. */
static void rocket_features(sc_state *s, const sc_rocket_model *m, const double *win,
                            int32_t n, float *features)
{
    int32_t j, k, comb = 0, cstart = 0, fstart = 0;
    int32_t cs[84], fs[84], lo[84], hi[84];
    derive(s, m, win, n);
    block_prep(s, m, n);
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j], nf = m->nfpd[j];
        for (k = 0; k < 84; ++k) {
            /* aeon pads every other (dilation, kernel): the others count the positions
             * whose taps all lie inside the window */
            const int32_t p1 = ((j % 2) + k) % 2;
            int32_t f;
            cs[k] = cstart;
            fs[k] = fstart + k * nf;
            lo[k] = p1 == 0 ? 0 : 4 * d;
            hi[k] = p1 == 0 ? n : n - 4 * d;
            cstart += m->ncpc[comb + k];
            for (f = 0; f < nf; ++f) s->fixed[fstart + k * nf + f] = 0;
        }
        block_counts(s, m, j, n, 0, n, cs, fs, lo, hi);
        comb += 84;
        fstart += 84 * nf;
    }
    counts_to_features(s, m, n, features);
}

/* The linear map (standardisation folded in) in fixed point: feature f = F 2^-30 exactly
 * (a float32 in [0, 1]), weight w = W 2^-t, accumulated in int64 units of 2^-(30+t-16).
 * Integer sums, so any order gives them: SC_SCORE_G outputs at a time, their sums in
 * registers down the feature-major weights, then the outputs left one at a time. */
#define SC_SCORE_G 3
static void rocket_scores(const sc_state *s, const sc_rocket_model *m, double *z)
{
    const int32_t no = m->n_out, nk = m->n_feat;
    const int32_t *fx = s->fixed;
    int32_t o = 0, k;
    for (; o + SC_SCORE_G <= no; o += SC_SCORE_G) {
        const int32_t *w = m->weight + o;
        int64_t a0 = m->offset[o], a1 = m->offset[o + 1], a2 = m->offset[o + 2];
        for (k = 0; k < nk; ++k, w += no) {
            const int64_t f = fx[k];
            a0 += (f * (int64_t)w[0]) >> 16;
            a1 += (f * (int64_t)w[1]) >> 16;
            a2 += (f * (int64_t)w[2]) >> 16;
        }
        z[o] = (double)a0 * m->unit;
        z[o + 1] = (double)a1 * m->unit;
        z[o + 2] = (double)a2 * m->unit;
    }
    for (; o < no; ++o) {
        const int32_t *w = m->weight + o;
        int64_t a0 = m->offset[o];
        for (k = 0; k < nk; ++k, w += no) a0 += ((int64_t)fx[k] * (int64_t)w[0]) >> 16;
        z[o] = (double)a0 * m->unit;
    }
}

int sc_rocket_window(sc_state *s, int32_t model, const double *win, int32_t n,
                     float *features, float *scores, float *proba)
{
    const sc_rocket_model *m;
    double zd[SC_MAX_OUTPUTS + 1];
    float z[SC_MAX_OUTPUTS + 1], zmax, tot = 0.0f, temp;
    int32_t o, nz;
    if (model < 0 || model >= SC_N_ROCKET) return SC_E_RANGE;
    m = &sc_rockets[model];
    if (n != m->window || n > SC_ACC_RING) return SC_E_RANGE;
    if (!finite3(win, m->n_axes * n)) return SC_E_NONFINITE;
    rocket_features(s, m, win, n, features);
    rocket_scores(s, m, zd);
    for (o = 0; o < m->n_out; ++o) {
        z[o] = (float)zd[o];
        if (scores) scores[o] = z[o];
    }
    if (!proba) return SC_OK;
    if (m->n_out == 1) {
        z[1] = z[0];
        z[0] = m->kind == 0 ? -z[1] : 0.0f;
        nz = 2;
    } else {
        nz = m->n_out;
    }
    temp = (float)m->temperature;
    zmax = z[0] / temp;
    for (o = 0; o < nz; ++o) { z[o] = z[o] / temp; if (z[o] > zmax) zmax = z[o]; }
    for (o = 0; o < nz; ++o) { z[o] = expf(z[o] - zmax); tot += z[o]; }
    for (o = 0; o < m->n_labels; ++o) proba[o] = 0.0f;
    for (o = 0; o < nz; ++o) proba[m->cols[o]] = z[o] / tot;
    return SC_OK;
}

/* The newest window of a model's frames into s->win (axes x frames). */
static int rocket_gather(sc_state *s, const sc_rocket_model *m)
{
    int32_t n = m->window, a, t, f0;
    if (s->n_acc < n) return SC_E_NOT_READY;
    f0 = s->n_acc - n;
    for (a = 0; a < 3; ++a)
        for (t = 0; t < n; ++t) s->win[a * n + t] = s->acc[(f0 + t) % SC_ACC_RING][a];
    return SC_OK;
}

int sc_rocket(sc_state *s, int32_t model, float *features, float *scores, float *proba)
{
    int r;
    if (model < 0 || model >= SC_N_ROCKET) return SC_E_RANGE;
    r = rocket_gather(s, &sc_rockets[model]);
    if (r != SC_OK) return r;
    return sc_rocket_window(s, model, s->win, sc_rockets[model].window, features, scores, proba);
}

static void derive_newest(sc_state *s);

int sc_acc_push(sc_state *s, const double *acc)
{
    if (!finite3(acc, 3)) return SC_E_NONFINITE;
    memcpy(s->acc[s->n_acc % SC_ACC_RING], acc, sizeof(double) * 3);
    s->n_acc += 1;
    derive_newest(s);
    return SC_OK;
}

/* ------------------------------------------------------------------ recall */

/* The recall of query row `row` (an (ADL, sub-task) key) in force state fs. */
static int32_t recall_row(int32_t row, int32_t force_state, int32_t *d1, int32_t *d2)
{
    int32_t p, f, j, w, best = -1, b1 = 1 << 30, b2 = 1 << 30;
    uint32_t q[SC_R_NW];  /* the query: program vector ^ key ^ force, once for every item */
    p = sc_r_route_pv[row][force_state];
    f = sc_r_route_f[row][force_state];
    for (w = 0; w < SC_R_NW; ++w) q[w] = sc_r_pvs[p][w] ^ sc_r_keys[row][w] ^ sc_r_forces[f][w];
    for (j = 0; j < SC_N_ACT; ++j) {
        const int32_t d = sc_hamming(q, sc_r_act[j], SC_R_NW);
        if (d < b1) { b2 = b1; b1 = d; best = j; }
        else if (d < b2) b2 = d;
    }
    if (d1) *d1 = b1;
    if (d2) *d2 = b2;
    return best;
}

int sc_recall(int32_t adl, int32_t subtask, int32_t force_state, int32_t *d1, int32_t *d2)
{
    if (adl < 0 || adl >= SC_N_ADL || subtask < 0 || subtask >= sc_n_subtasks[adl]
        || force_state < 0 || force_state >= 4) return SC_E_RANGE;
    return recall_row(sc_r_row[adl][subtask], force_state, d1, d2);
}

/* Every query's recall into s->recall: recall is a function of the (ADL, sub-task) row and
 * the force state alone, so the session looks it up (sc_reset makes the table: 4 queries a
 * row, each as long as one decision's recall). */
static void recall_table(sc_state *s)
{
    int32_t row, fs, d1, d2;
    for (row = 0; row < SC_R_NSUB; ++row)
        for (fs = 0; fs < 4; ++fs) {
            s->recall[row][fs][0] = (int16_t)recall_row(row, fs, &d1, &d2);
            s->recall[row][fs][1] = (int16_t)d1;
            s->recall[row][fs][2] = (int16_t)d2;
        }
}

/* ------------------------------------------------------------------ numpy's arithmetic */

/* The sum numpy's add.reduce gives a contiguous array: pairwise, blocks of eight
 * accumulators up to 128 values (so the trackers round as the Python session does). One
 * definition for both types: np_sum in double, sum_f in float for the frame tracker's joint
 * belief (single precision runs on the Cortex-M4's FPU, where double is software). */
#define SC_PAIRWISE_SUM(NAME, T)                                                           \
    static T NAME(const T *a, int32_t n)                                                   \
    {                                                                                      \
        int32_t i, j;                                                                      \
        if (n < 8) {                                                                       \
            T r = 0;                                                                       \
            for (i = 0; i < n; ++i) r += a[i];                                             \
            return r;                                                                      \
        }                                                                                  \
        if (n <= 128) {                                                                    \
            T r[8], res;                                                                   \
            for (j = 0; j < 8; ++j) r[j] = a[j];                                           \
            for (i = 8; i < n - (n % 8); i += 8)                                           \
                for (j = 0; j < 8; ++j) r[j] += a[i + j];                                  \
            res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));       \
            for (; i < n; ++i) res += a[i];                                                \
            return res;                                                                    \
        }                                                                                  \
        i = n / 2;                                                                         \
        i -= i % 8;                                                                        \
        return NAME(a, i) + NAME(a + i, n - i);                                            \
    }
SC_PAIRWISE_SUM(np_sum, double)
SC_PAIRWISE_SUM(sum_f, float)

/* x ** e as numpy computes an array to a scalar power (its exact special cases first). */
static double np_pow(double x, double e)
{
    if (e == 1.0) return x;
    if (e == 0.5) return sqrt(x);
    if (e == 2.0) return x * x;
    if (e == 0.0) return 1.0;
    if (e == -1.0) return 1.0 / x;
    return pow(x, e);
}

/* The first index of the largest value (numpy's argmax). */
static int32_t argmax_d(const double *p, int32_t n)
{
    int32_t i, best = 0;
    for (i = 1; i < n; ++i) if (p[i] > p[best]) best = i;
    return best;
}

/* Posterior of a classifier over its labels, in double from the fixed-point scores, as
 * CompiledSubtask.predict_proba. */
static void rocket_posterior(const sc_state *s, const sc_rocket_model *m, double *proba)
{
    double z[SC_MAX_OUTPUTS + 1], zmax, tot, inv;
    int32_t o, nz;
    rocket_scores(s, m, z);
    if (m->n_out == 1) {
        z[1] = z[0];
        z[0] = m->kind == 0 ? -z[1] : 0.0;
        nz = 2;
    } else {
        nz = m->n_out;
    }
    /* the softmax with expf (the FPU's; exp is software on the Cortex-M4, 2,100
     * instructions a call against 120) and one software division each for the temperature
     * and the sum (about 400 instructions each; the others are multiplies): the posteriors
     * move by about 1e-7 relative, what the frame tracker's float belief rounds them by
     * anyway */
    inv = 1.0 / m->temperature;
    for (o = 0; o < nz; ++o) z[o] = z[o] * inv;
    zmax = z[0];
    for (o = 1; o < nz; ++o) if (z[o] > zmax) zmax = z[o];
    for (o = 0; o < nz; ++o) z[o] = (double)expf((float)(z[o] - zmax));
    tot = np_sum(z, nz);
    inv = 1.0 / tot;
    for (o = 0; o < nz; ++o) z[o] = z[o] * inv;
    for (o = 0; o < m->n_labels; ++o) proba[o] = 0.0;
    for (o = 0; o < nz; ++o) proba[m->cols[o]] = z[o];
}

int sc_rocket_proba(sc_state *s, int32_t model, double *proba)
{
    const sc_rocket_model *m;
    int r;
    if (model < 0 || model >= SC_N_ROCKET) return SC_E_RANGE;
    m = &sc_rockets[model];
    r = rocket_gather(s, m);
    if (r != SC_OK) return r;
    rocket_features(s, m, s->win, m->window, 0);
    rocket_posterior(s, m, proba);
    return SC_OK;
}

/* ------------------------------------------------------------------ MiniRocket, incremental */

/* Frames at a window's start whose derived values are the window's own: the jerk's first
 * frame, the moving std's first std_frames - 1. */
static int32_t left_frames(const sc_rocket_model *m)
{
    int32_t g, l = 0;
    for (g = 0; g < m->n_groups; ++g) {
        int32_t v = m->groups[g] == 2 ? 1 : m->groups[g] == 1 ? m->std_frames - 1 : 0;
        if (v > l) l = v;
    }
    return l;
}

/* The stream's derived values of the newest accelerometer frame T (into zr): raw, the
 * moving std over STD_FRAMES frames (two passes, the correctly rounded value a window almost
 * always gets too; a query checks) and the jerk. */
static void derive_newest(sc_state *s)
{
    const int32_t T = s->n_acc - 1, r = T % SC_ACC_RING;
    const int32_t w = SC_STD_FRAMES < T + 1 ? SC_STD_FRAMES : T + 1;
    int32_t a, i;
    for (a = 0; a < 3; ++a) {
        double mean = 0.0, ss = 0.0;
        for (i = 0; i < w; ++i) mean += s->acc[(T - i) % SC_ACC_RING][a];
        mean /= (double)w;
        for (i = 0; i < w; ++i) {
            double e = s->acc[(T - i) % SC_ACC_RING][a] - mean;
            ss += e * e;
        }
        s->zr[r][a] = (float)s->acc[r][a];
        s->zr[r][3 + a] = (float)sqrt(ss / (double)w);
        s->zr[r][6 + a] = T > 0 ? (float)(s->acc[r][a] - s->acc[(T - 1) % SC_ACC_RING][a])
                                : 0.0f;
    }
}

/* The three streams: the current ADL's sub-task and recent-motion classifiers, and the
 * accelerometer ADL classifier. Each keeps, for every position whose kernels lie inside its
 * window and clear of the window-local derived frames, the comparison bits (one per feature,
 * by the position's centre frame) and their sums over the newest window. */
static uint32_t *slot_bits(sc_state *s, int32_t k)
{
    return k == 0 ? s->bits0 : k == 1 ? s->bits1 : s->bits2;
}

static uint16_t *slot_cnt(sc_state *s, int32_t k)
{
    return k == 0 ? s->cnt0 : k == 1 ? s->cnt1 : s->cnt2;
}

static const int32_t sc_slot_fw[3] = {SC_S0_FW, SC_S1_FW, SC_S2_FW};

static int has_group(const sc_rocket_model *m, int32_t code)
{
    int32_t g;
    for (g = 0; g < m->n_groups; ++g) if (m->groups[g] == code) return 1;
    return 0;
}

/* Fold the newest frame into slot k: the position it completes comes in, the one that
 * leaves the window's cached range goes out. */
static void slot_push(sc_state *s, int32_t k)
{
    const int32_t mi = s->slot_model[k], T = s->n_acc - 1;
    const sc_rocket_model *m;
    uint32_t *bits = slot_bits(s, k);
    uint16_t *cnt = slot_cnt(s, k);
    int32_t n, L, rel, j, kk, comb = 0, cstart = 0, fstart = 0, fw = sc_slot_fw[k];
    sc_taps tp;
    if (mi < 0) return;
    m = &sc_rockets[mi];
    n = m->window;
    L = left_frames(m);
    rel = T - s->slot_start[k];
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j], nf = m->nfpd[j], c = T - 4 * d, c_old = T - n + 4 * d + L;
        const int in = n - 1 >= 8 * d + L && c - 4 * d - s->slot_start[k] >= L;
        int out = n - 1 >= 8 * d + L && rel >= n;
        if (out && k < 2 && c_old >= s->pend_lo[k][j] && c_old <= s->pend_hi[k][j]) {
            /* a refilled position not counted yet leaves: it never will be */
            s->pend_lo[k][j] = c_old + 1;
            out = 0;
        }
        if (in) prep_stream(s, m, c, d, &tp);
        for (kk = 0; kk < 84; ++kk, ++comb) {
            const int32_t nc = m->ncpc[comb];
            int32_t f;
            if (in) {
                float cv = conv_of(&tp, m->cidx + cstart, nc, kk);
                uint32_t *row = bits + (c % n) * fw;
                for (f = fstart; f < fstart + nf; ++f) {
                    uint32_t bit = cv > m->bias[f];
                    row[f >> 5] = (row[f >> 5] & ~(1u << (f & 31))) | (bit << (f & 31));
                    cnt[f] = (uint16_t)(cnt[f] + bit);
                }
            }
            if (out) {
                const uint32_t *row = bits + (c_old % n) * fw;
                for (f = fstart; f < fstart + nf; ++f)
                    cnt[f] = (uint16_t)(cnt[f] - ((row[f >> 5] >> (f & 31)) & 1u));
            }
            cstart += nc;
            fstart += nf;
        }
    }
}

/* The bits of slot k's cached positions of dilation j centred on stream frames c0 .. c1
 * into their rows, and their sums: what slot_push's incoming positions give, from the
 * stream's values and the same additions in the same order, but a kernel at a time over the
 * run of positions (as block_counts). Every tap of these positions is a stream frame still
 * in the ring. */
static void block_fill(sc_state *s, const sc_rocket_model *m, int32_t k, int32_t j,
                       int32_t c0, int32_t c1, const int32_t *cs, const int32_t *fs)
{
    const int32_t d = m->dil[j], nf = m->nfpd[j], n = m->window, fw = sc_slot_fw[k];
    const int32_t np = c1 - c0 + 1, len = np + 8 * d, base = c0 - 4 * d;
    const int32_t *ncpc = m->ncpc + j * 84;
    uint32_t *bits = slot_bits(s, k);
    uint16_t *cnt = slot_cnt(s, k);
    float *out = s->u.mr.out;
    int32_t ch, p, g, t, kk, f;
    if (np <= 0) return;
    for (ch = 0; ch < m->n_in; ++ch) {
        const int32_t col = zr_col(m, ch);
        float *x3 = s->u.mr.x3[ch], *al = s->u.mr.alpha[ch];
        for (t = 0; t < len; ++t) out[t] = s->zr[(base + t) % SC_ACC_RING][col];
        for (p = 0; p < np; ++p) {  /* alpha, as prep_stream */
            const float *v = out + p + 4 * d;
            float a = -v[0];
            for (g = 4; g >= 1; --g) a = a + -v[-g * d];
            for (g = 1; g <= 4; ++g) a = a + -v[g * d];
            al[p] = a;
        }
        for (t = 0; t < len; ++t) x3[t] = 3.0f * out[t];
    }
    for (kk = 0; kk < 84; ++kk) {
        const int32_t o0 = sc_kernel_idx[kk][0] * d, o1 = sc_kernel_idx[kk][1] * d;
        const int32_t o2 = sc_kernel_idx[kk][2] * d;
        const int32_t *chs = m->cidx + cs[kk];
        for (ch = 0; ch < ncpc[kk]; ++ch) {
            const float *al = s->u.mr.alpha[chs[ch]], *x3 = s->u.mr.x3[chs[ch]];
            if (ch == 0)
                for (p = 0; p < np; ++p) out[p] = ((al[p] + x3[p + o0]) + x3[p + o1]) + x3[p + o2];
            else
                for (p = 0; p < np; ++p)
                    out[p] = out[p] + (((al[p] + x3[p + o0]) + x3[p + o1]) + x3[p + o2]);
        }
        for (f = fs[kk]; f < fs[kk] + nf; ++f) {
            const float bias = m->bias[f];
            const uint32_t w = (uint32_t)f >> 5, mask = 1u << (f & 31);
            int32_t c = 0, r = c0 % n;
            for (p = 0; p < np; ++p, r = r + 1 == n ? 0 : r + 1) {
                uint32_t *row = bits + r * fw + w;
                if (out[p] > bias) {
                    *row |= mask;
                    c += 1;
                } else {
                    *row &= ~mask;
                }
            }
            cnt[f] = (uint16_t)(cnt[f] + c);
        }
    }
}

/* Slot k starts over on model mi with the newest `frames` frames already pushed: the cached
 * positions that those frames' pushes would have brought in and left in the window. Slot 2
 * counts them at once; slots 0 and 1 (a new ADL's) note them as pending (pend_lo .. pend_hi
 * per dilation), for fill_some to count on the frames before their first query and
 * slot_features to finish: the same bits and sums, on an earlier frame or the query's. */
static void fill_run(sc_state *s, int32_t k, int32_t j, int32_t c0, int32_t c1);

static void slot_fill(sc_state *s, int32_t k, int32_t mi, int32_t frames)
{
    const int32_t newest = s->n_acc, T = newest - 1;
    const sc_rocket_model *m;
    int32_t j, n, L, first;
    s->slot_model[k] = mi;
    s->slot_start[k] = newest - frames;
    memset(slot_cnt(s, k), 0, k == 0 ? sizeof s->cnt0 : k == 1 ? sizeof s->cnt1
                                                                : sizeof s->cnt2);
    if (k < 2)
        for (j = 0; j < SC_MAX_DIL; ++j) {
            s->pend_lo[k][j] = 0;
            s->pend_hi[k][j] = -1;
        }
    if (mi < 0 || frames <= 0) return;
    m = &sc_rockets[mi];
    n = m->window;
    L = left_frames(m);
    first = s->slot_start[k] > T - n + 1 ? s->slot_start[k] : T - n + 1;
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j];
        if (n - 1 < 8 * d + L) continue;
        if (k < 2) {
            s->pend_lo[k][j] = first + 4 * d + L;
            s->pend_hi[k][j] = T - 4 * d;
        } else {
            fill_run(s, k, j, first + 4 * d + L, T - 4 * d);
        }
    }
}

/* block_fill of slot k's positions c0 .. c1 of dilation j. */
static void fill_run(sc_state *s, int32_t k, int32_t j, int32_t c0, int32_t c1)
{
    const sc_rocket_model *m = &sc_rockets[s->slot_model[k]];
    int32_t cs[84], fs[84], i, kk, cstart = 0, fstart = 0;
    for (i = 0; i < j; ++i) {
        for (kk = 0; kk < 84; ++kk) cstart += m->ncpc[i * 84 + kk];
        fstart += 84 * m->nfpd[i];
    }
    for (kk = 0; kk < 84; ++kk) {
        cs[kk] = cstart;
        fs[kk] = fstart;
        cstart += m->ncpc[j * 84 + kk];
        fstart += m->nfpd[j];
    }
    block_fill(s, m, k, j, c0, c1, cs, fs);
}

/* Work units of one position of dilation j (its kernels' channel terms and comparisons:
 * what block_fill's cost grows with). */
static int32_t fill_cost(const sc_rocket_model *m, int32_t j)
{
    int32_t kk, u = 84 * m->nfpd[j];
    for (kk = 0; kk < 84; ++kk) u += m->ncpc[j * 84 + kk];
    return u;
}

/* The units of slot k's refill still pending. */
static int32_t fill_left(const sc_state *s, int32_t k)
{
    const int32_t mi = s->slot_model[k];
    int32_t j, u = 0;
    if (mi < 0) return 0;
    for (j = 0; j < sc_rockets[mi].n_dil; ++j)
        if (s->pend_hi[k][j] >= s->pend_lo[k][j])
            u += (s->pend_hi[k][j] - s->pend_lo[k][j] + 1) * fill_cost(&sc_rockets[mi], j);
    return u;
}

/* Count about `budget` units of slot k's pending positions (at least SC_FILL_MIN positions
 * a run, so that a run's set-up stays small beside it), newest first: the oldest pending
 * position is the next to leave the window, and then needs no counting (slot_push). Returns
 * the units left of the budget. */
#define SC_FILL_MIN 8
static int32_t fill_some(sc_state *s, int32_t k, int32_t budget)
{
    const int32_t mi = s->slot_model[k];
    int32_t j;
    if (mi < 0) return budget;
    for (j = sc_rockets[mi].n_dil - 1; j >= 0 && budget > 0; --j) {
        const int32_t lo = s->pend_lo[k][j], hi = s->pend_hi[k][j];
        const int32_t u = fill_cost(&sc_rockets[mi], j);
        int32_t np = budget / u;
        if (lo > hi) continue;
        if (np < SC_FILL_MIN) np = SC_FILL_MIN;
        if (np > hi - lo + 1) np = hi - lo + 1;
        fill_run(s, k, j, hi - np + 1, hi);
        s->pend_hi[k][j] = hi - np;
        budget -= np * u;
    }
    return budget;
}

/* Each kernel of dilation j: its first combination index and feature (cs, fs) and its range
 * [lo, hi) of positions (aeon pads every other (dilation, kernel)), from the running offsets
 * *cstart and *fstart of the dilations before, which it moves past dilation j. */
static void kernel_ranges(const sc_rocket_model *m, int32_t j, int32_t n, int32_t *cstart,
                          int32_t *fstart, int32_t *cs, int32_t *fs, int32_t *lo, int32_t *hi)
{
    const int32_t d = m->dil[j], nf = m->nfpd[j];
    int32_t kk;
    for (kk = 0; kk < 84; ++kk) {
        const int32_t p1 = ((j % 2) + kk) % 2;
        cs[kk] = *cstart;
        fs[kk] = *fstart;
        lo[kk] = p1 == 0 ? 0 : 4 * d;
        hi[kk] = p1 == 0 ? n : n - 4 * d;
        *cstart += m->ncpc[j * 84 + kk];
        *fstart += nf;
    }
}

/* Ahead of a query of slot k (0 or 1) when `at` frames will have been pushed, on the window
 * that starts at stream frame s0 = at - window, with frames s0 .. n_acc - 1 pushed: the counts of the positions near the window's left end
 * (those the cache does not hold, below 4 d + L) of every dilation whose taps of these
 * positions lie in those frames, into edge0/1, tagged with the model and s0. They are
 * block_counts of the window's own derived channels, which for these frames are those of
 * the pushed frames alone (raw, jerk and the moving std are causal from the window's
 * start), so the query adds them for its own: the same integers. */
static uint16_t *slot_edge(sc_state *s, int32_t k) { return k == 0 ? s->edge0 : s->edge1; }

static void edge_ahead(sc_state *s, int32_t k, int32_t at, int32_t j0, int32_t j1)
{
    const int32_t mi = s->slot_model[k];
    const sc_rocket_model *m;
    uint16_t *e = slot_edge(s, k);
    int32_t n, L, s0, have, j, t, a, f, mask, cstart = 0, fstart = 0;
    int32_t cs[84], fs[84], lo[84], hi[84];
    if (mi < 0) {
        s->edge_mask[k] = 0;
        return;
    }
    m = &sc_rockets[mi];
    n = m->window;
    L = left_frames(m);
    s0 = at - n;
    have = s->n_acc - s0;
    /* dilations from j0 on add to those an earlier frame counted for the same window */
    mask = j0 > 0 && s->edge_model[k] == mi && s->edge_s0[k] == s0 ? s->edge_mask[k] : 0;
    s->edge_mask[k] = 0;
    if (s0 < 0 || have <= 0 || have > n || m->n_dil > 31) return;
    for (a = 0; a < m->n_axes; ++a)
        for (t = 0; t < have; ++t) s->win[a * have + t] = s->acc[(s0 + t) % SC_ACC_RING][a];
    derive(s, m, s->win, have);
    block_prep(s, m, have);
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j], f0 = fstart;
        kernel_ranges(m, j, n, &cstart, &fstart, cs, fs, lo, hi);
        for (f = f0; f < fstart; ++f) s->fixed[f] = 0;
        /* another frame's dilation, one the query counts whole, or one whose left
         * positions need later frames */
        if (j < j0 || j >= j1 || n - 1 < 8 * d + L || 8 * d + L > have) continue;
        block_counts(s, m, j, n, 0, 4 * d + L, cs, fs, lo, hi);
        for (f = f0; f < fstart; ++f) e[f] = (uint16_t)s->fixed[f];
        mask |= 1 << j;
    }
    s->edge_model[k] = mi;
    s->edge_s0[k] = s0;
    s->edge_mask[k] = mask;
}

/* Features of slot k's newest window into s->fixed (F of F 2^-30) and `features`: the cached
 * sums, plus the positions the cache does not hold (the padded kernels near both ends of the
 * window, and the window-local frames), computed from the window's own derived channels; a
 * cached position that sees a frame whose window value differs from the stream's (a
 * last-place difference of the moving std) is recounted. Bit-identical to rocket_features
 * of the same window. */
static int slot_features(sc_state *s, int32_t k, float *features)
{
    const int32_t mi = s->slot_model[k];
    const sc_rocket_model *m;
    const uint32_t *bits = slot_bits(s, k);
    const uint16_t *cnt = slot_cnt(s, k);
    int32_t n, L, s0, j, kk, p, t, ch, f, cstart = 0, fstart = 0, any = 0,
            fw = sc_slot_fw[k];
    int32_t cs[84], fs[84], lo[84], hi[84], edges = 0;
    sc_taps tp;
    if (mi < 0) return SC_E_RANGE;
    m = &sc_rockets[mi];
    n = m->window;
    if (s->n_acc - s->slot_start[k] < n) return SC_E_NOT_READY;
    if (k < 2) fill_some(s, k, 0x7FFFFFFF);  /* what the frames before left of a refill */
    L = left_frames(m);
    s0 = s->n_acc - n;
    if (k < 2 && s->edge_mask[k] && s->edge_model[k] == mi && s->edge_s0[k] == s0)
        edges = s->edge_mask[k];  /* the left ends of these dilations were counted ahead */
    rocket_gather(s, m);
    derive(s, m, s->win, n);
    block_prep(s, m, n);
    for (t = 0; t < n; ++t) {
        s->dirty[t] = 0;
        if (t < L) continue;
        for (ch = 0; ch < m->n_in; ++ch)
            if (s->x[ch][t] != s->zr[(s0 + t) % SC_ACC_RING][zr_col(m, ch)]) s->dirty[t] = 1;
        any |= s->dirty[t];
    }
    if (any && !has_group(m, 1)) {
        /* never met (raw and jerk are the stream's values bit for bit); were it, the
         * window is counted whole */
        rocket_features(s, m, s->win, n, features);
        return SC_OK;
    }
    for (j = 0; j < m->n_dil; ++j) {
        const int32_t d = m->dil[j], nf = m->nfpd[j], a0 = 4 * d + L, a1 = n - 4 * d;
        const int inter = n - 1 >= 8 * d + L, f0 = fstart;
        kernel_ranges(m, j, n, &cstart, &fstart, cs, fs, lo, hi);
        for (f = f0; f < fstart; ++f) s->fixed[f] = inter ? cnt[f] : 0;
        if (!inter) {
            block_counts(s, m, j, n, 0, n, cs, fs, lo, hi);
            continue;
        }
        if ((edges >> j) & 1) {
            const uint16_t *e = slot_edge(s, k);
            for (f = fs[0]; f < fs[0] + 84 * nf; ++f) s->fixed[f] += e[f];
        } else {
            block_counts(s, m, j, n, 0, a0, cs, fs, lo, hi);
        }
        block_counts(s, m, j, n, a1, n, cs, fs, lo, hi);
        if (!any) continue;
        /* a cached position that sees a frame whose moving std the window computes
         * differently: its bits again, less the kept ones */
        for (p = a0; p < a1; ++p) {
            int seen_dirty = 0, g;
            for (g = -4; g <= 4; ++g) seen_dirty |= s->dirty[p + g * d];
            if (!seen_dirty) continue;
            prep_window(s, m, p, d, n, &tp);
            for (kk = 0; kk < 84; ++kk) {
                const int32_t cb = j * 84 + kk;
                float cv;
                int32_t f;
                cv = conv_of(&tp, m->cidx + cs[kk], m->ncpc[cb], kk);
                for (f = fs[kk]; f < fs[kk] + nf; ++f)
                    s->fixed[f] += (int32_t)(cv > m->bias[f])
                        - (int32_t)((bits[((s0 + p) % n) * fw + (f >> 5)] >> (f & 31)) & 1u);
            }
        }
    }
    counts_to_features(s, m, n, features);
    return SC_OK;
}

/* The posterior of slot k's newest window, as sc_rocket_proba of its model. */
static int slot_proba(sc_state *s, int32_t k, double *proba)
{
    int r = slot_features(s, k, 0);
    if (r != SC_OK) return r;
    rocket_posterior(s, &sc_rockets[s->slot_model[k]], proba);
    return SC_OK;
}

/* For tests: the features of stream `slot` (0 sub-task, 1 recent motion, 2 ADL) and the
 * number of its window's frames whose moving std differed from the stream's (recounted). */
int sc_stream_features(sc_state *s, int32_t slot, float *features)
{
    int32_t t, n = 0;
    int r;
    if (slot < 0 || slot > 2) return SC_E_RANGE;
    r = slot_features(s, slot, features);
    if (r != SC_OK) return r;
    for (t = 0; t < sc_rockets[s->slot_model[slot]].window; ++t) n += s->dirty[t];
    return n;
}

/* For tests: the work units (fill_cost) of stream `slot`'s refill still to count. */
int32_t sc_stream_pending(const sc_state *s, int32_t slot)
{
    return slot < 0 || slot > 1 ? 0 : fill_left(s, slot);
}

/* For tests: the dilations of stream `slot`'s newest window whose left ends its query takes
 * from the counts made ahead (edge_ahead), as bits. */
int32_t sc_stream_edges(const sc_state *s, int32_t slot)
{
    int32_t mi;
    if (slot < 0 || slot > 1) return 0;
    mi = s->slot_model[slot];
    if (mi < 0 || s->edge_model[slot] != mi
        || s->edge_s0[slot] != s->n_acc - sc_rockets[mi].window) return 0;
    return s->edge_mask[slot];
}


/* ------------------------------------------------------------------ the session */

static void slot_push(sc_state *s, int32_t k);
static void slot_fill(sc_state *s, int32_t k, int32_t mi, int32_t frames);
static int slot_proba(sc_state *s, int32_t k, double *proba);

void sc_emg_reset(sc_state *s)
{
    s->n_emg = 0;
    memset(s->counts, 0, sizeof s->counts);
    memset(s->wplanes, 0, sizeof s->wplanes);
}

/* What ControllerSession._restart_windows forgets: the windows, the ADL and its run. */
static void restart_windows(sc_state *s)
{
    int32_t a;
    s->n_pushed = s->n_held = s->have_good = 0;
    memset(s->held_flags, 0, sizeof s->held_flags);
    sc_emg_reset(s);
    s->adl = -1;
    s->adl_conf = 0.0;
    for (a = 0; a < SC_N_ADL; ++a) s->adl_belief[a] = 1.0 / (double)SC_N_ADL;
    s->run = s->prior_ready = s->first_query = 0;
    s->current = s->last = -1;
    slot_fill(s, 0, -1, 0);
    slot_fill(s, 1, -1, 0);
    slot_fill(s, 2, SC_ACC_ADL_MODEL, 0);
}

void sc_reset(sc_state *s)
{
    memset(s, 0, sizeof *s);
    s->force = -1;
    recall_table(s);
    restart_windows(s);
}

static int holding(const sc_state *s) { return s->hold_frames >= SC_HOLD_CONFIRM; }

/* The sensor checks (SensorCheck: range, stuck, jump); 0 or the reason bit. */
static int32_t check_emg(sc_state *s, const double *v)
{
    int32_t i, same = s->have_prev_emg, any = 0;
    double lo = v[0], hi = v[0];
    for (i = 0; i < SC_N_CH && same; ++i) same = v[i] == s->prev_emg[i];
    if (same) {
        if (s->repeats < SC_STUCK_FRAMES) s->repeats += 1;
    } else {
        s->repeats = 1;
        memcpy(s->prev_emg, v, sizeof s->prev_emg);
        s->have_prev_emg = 1;
    }
    for (i = 0; i < SC_N_CH; ++i) {
        any |= v[i] != 0.0;
        if (v[i] < lo) lo = v[i];
        if (v[i] > hi) hi = v[i];
    }
    if (s->repeats >= SC_STUCK_FRAMES || !any) return SC_R_STUCK_EMG;
    if (lo < 0.0 || hi > SC_EMG_HI) return SC_R_IMPLAUSIBLE_EMG;
    return 0;
}

static int32_t check_acc(sc_state *s, const double *v)
{
    int32_t i;
    double top = 0.0, step = 0.0;
    for (i = 0; i < 3; ++i) {
        double a = fabs(v[i]), d = fabs(v[i] - s->prev_acc[i]);
        if (a > top) top = a;
        if (d > step) step = d;
    }
    if (top > SC_ACC_HI) return SC_R_IMPLAUSIBLE_ACC;
    i = s->have_prev_acc && step > SC_ACC_STEP;
    memcpy(s->prev_acc, v, sizeof s->prev_acc);  /* a real jump is followed by the same level */
    s->have_prev_acc = 1;
    return i ? SC_R_IMPLAUSIBLE_ACC : 0;
}

/* RestWatch: fold in one frame's checked EMG (0 when bad); 1 on the frame a rest begins. */
static int rest_update(sc_state *s, const double *emg, int contact)
{
    int32_t i, k;
    double sum = 0.0;
    if (!emg) return 0;
    s->rest_levels[s->rest_pos] = np_sum(emg, SC_N_CH) / (double)SC_N_CH;
    s->rest_pos = (s->rest_pos + 1) % SC_REST_RING;
    if (s->rest_n < SC_REST_RING) s->rest_n += 1;
    s->rest_contact = contact ? 0 : (s->rest_contact < SC_REST_ENTER ? s->rest_contact + 1
                                                                      : SC_REST_ENTER);
    k = s->resting ? SC_REST_EXIT : SC_REST_ENTER;
    if (s->rest_n < k || (!s->resting && s->rest_contact < SC_REST_ENTER)) return 0;
    for (i = 0; i < k; ++i)  /* the newest k levels, oldest first, as Python's sum */
        sum += s->rest_levels[(s->rest_pos - k + i + SC_REST_RING) % SC_REST_RING];
    if (s->resting) {
        if (sum / (double)k >= SC_REST_THRESHOLD) {
            s->resting = 0;
            s->rest_n = 0;  /* a new rest needs enter_frames quiet frames of its own */
        }
        return 0;
    }
    if (sum / (double)k < SC_REST_THRESHOLD) {
        s->resting = 1;
        return 1;
    }
    return 0;
}

/* ADLFilter: fold in one recognition (and the accelerometer's posterior); the ADL. */
static int32_t filter_update(sc_state *s, const double *proba, const double *acc)
{
    int32_t a;
    double b[SC_N_ADL], sw = holding(s) && s->adl >= 0 ? SC_HELD_SWITCH : SC_SWITCH, tot;
    for (a = 0; a < SC_N_ADL; ++a) {
        double lik = proba[a] > 1e-6 ? proba[a] : 1e-6;
        if (SC_ACC_WEIGHT != 0.0 && acc)
            lik = lik * np_pow(acc[a] > 1e-6 ? acc[a] : 1e-6, SC_ACC_WEIGHT);
        b[a] = ((1.0 - sw) * s->adl_belief[a] + sw / (double)SC_N_ADL) * lik;
    }
    tot = np_sum(b, SC_N_ADL);
    for (a = 0; a < SC_N_ADL; ++a) s->adl_belief[a] = b[a] / tot;
    return argmax_d(s->adl_belief, SC_N_ADL);
}

/* The change watch: the newest WATCH_FRAMES EMG frames alone give another ADL with at least
 * WATCH_CONFIDENCE (never while holding, under the hold rule). */
static int change_seen(sc_state *s)
{
    int32_t m = SC_WATCH_GRAMS, j;
    int32_t d[SC_N_ADL];
    double p[SC_N_ADL];
    if (SC_WATCH_FRAMES <= 0 || (SC_HOLD_RULE && holding(s))) return 0;
    /* its m newest n-grams: counted as they came (watch_slide), here only compared */
    count_threshold((const uint32_t (*)[SC_NW])s->wplanes, SC_WATCH_PLANES, m, sc_window_tie,
                    s->tmp[0]);
    adl_of_vector(s->tmp[0], 0, d);
    adl_softmax(d, p);
    j = argmax_d(p, SC_N_ADL);
    return j != s->adl && p[j] >= SC_WATCH_CONFIDENCE;
}

/* A new ADL: FrameTracker.start, with what is known of a hold since the activity began. */
static void start_adl(sc_state *s, int32_t adl)
{
    s->adl = adl;
    s->run = 1;
    s->started = s->has_joint = s->prior_ready = 0;
    s->current = s->last = -1;
    s->sub_conf = s->int_conf = s->last_conf = 0.0;
    memset(s->armed, 0, sizeof s->armed);
    s->held = holding(s) ? 1 : (s->held_ever ? -1 : 0);
    s->first_query = s->n_pushed + SC_REFILL;
    /* the new ADL's streams, refilled with the newest frames since the windows started */
    slot_fill(s, 0, sc_subtask_model[adl], s->n_pushed < SC_S0_RING ? s->n_pushed : SC_S0_RING);
    slot_fill(s, 1, sc_recent_model[adl], s->n_pushed < SC_S1_RING ? s->n_pushed : SC_S1_RING);
}

/* Predict: the duration model one period on; `prior` gets P(sub-task). In float (the joint
 * belief, the hazards and the moves): see docs/device.md, Numeric formats. */
static void run_prior(sc_state *s, int32_t n_pushed, double *prior)
{
    const int32_t a = s->adl, n = sc_n_subtasks[a], nt = sc_t_nticks[a];
    const float *h = sc_t_hazard[a];
    const float keep = (float)(1.0 - SC_FLOOR), spread = (float)(SC_FLOOR / (double)n);
    float *j = s->joint, *row = s->row;
    float leave[SC_MAX_SUB];
    int32_t i, k, d;
    if (!s->has_joint) {
        /* the stream has been in its first sub-task since it started, as far as it knows */
        int32_t col = n_pushed / SC_PERIOD;
        int changed = n_pushed - SC_WINDOW >= SC_ADL_PERIOD;  /* the ADL changed mid-stream */
        if (col > nt) col = nt;
        if (col < 1) col = 1;
        memset(j, 0, sizeof(float) * (size_t)(n * nt));
        for (i = 0; i < n; ++i) {
            double p = sc_t_initial[a][i];
            j[i * nt + col - 1] = (float)(changed ? 0.5 * p + 0.5 / (double)n : p);
        }
        s->has_joint = 1;
    } else {
        for (i = 0; i < n; ++i) {
            const float *r = j + i * nt, *hi = h + i * nt;
            for (d = 0; d < nt; ++d) row[d] = r[d] * hi[d];
            leave[i] = sum_f(row, nt);
        }
        for (i = 0; i < n; ++i) {
            float *r = j + i * nt, arrive = 0.0f;
            const float *hi = h + i * nt;
            for (k = 0; k < n; ++k) arrive += leave[k] * sc_t_move[a][k][i];
            for (d = 0; d < nt; ++d) row[d] = r[d] - r[d] * hi[d];  /* stay */
            r[0] = 0.0f;
            for (d = 1; d < nt; ++d) r[d] = row[d - 1];
            r[nt - 1] = r[nt - 1] + row[nt - 1];
            r[0] = r[0] + arrive;
            for (d = 0; d < nt; ++d) r[d] = keep * r[d];
            r[0] = r[0] + spread;
        }
    }
    for (i = 0; i < n; ++i) prior[i] = (double)sum_f(j + i * nt, nt);
}

/* run_prior, or the predict a frame without heavy work made ahead (advance): the joint
 * belief moved then, untouched since, so the same floats. */
static void predict(sc_state *s, int32_t n_pushed, double *prior)
{
    if (s->prior_ready) {
        memcpy(prior, s->prior_ahead, sizeof s->prior_ahead);
        s->prior_ready = 0;
        return;
    }
    run_prior(s, n_pushed, prior);
}

/* x ** e in single precision (numpy's exact special cases first). */
static float pow_f(double x, double e)
{
    if (e == 1.0) return (float)x;
    if (e == 0.5) return sqrtf((float)x);
    if (e == 2.0) return (float)(x * x);
    if (e == 0.0) return 1.0f;
    if (e == -1.0) return (float)(1.0 / x);
    return powf((float)x, (float)e);
}

/* The EMG sub-task model's scaled likelihood of the newest frames (1 where it has no class).
 * The discriminant in fixed point (see docs/device.md, Numeric formats): per channel the
 * sum of the frames' trunc(log level 2^S), times the int32 weights (coefficient / frames),
 * summed in int64 as rocket_scores; then the intercept in double and the softmax with expf. */
static void emg_likelihood(const sc_state *s, double *out)
{
    const int32_t a = s->adl, nc = sc_e_ncls[a];
    const int32_t *f = s->emg_q;  /* the frames' sums, kept by advance (exact integers) */
    double z[SC_MAX_SUB], zmax, tot;
    int32_t c, ch, i;
    for (c = 0; c < nc; ++c) {
        const int32_t *w = sc_e_weight[a][c];
        int64_t acc = 0;
        for (ch = 0; ch < SC_N_CH; ++ch) acc += ((int64_t)f[ch] * (int64_t)w[ch]) >> 16;
        z[c] = (double)acc * sc_e_unit[a][c] + sc_e_icpt[a][c];
    }
    /* the softmax with expf, as rocket_posterior's (exp is software on the Cortex-M4) */
    zmax = z[0];
    for (c = 1; c < nc; ++c) if (z[c] > zmax) zmax = z[c];
    for (c = 0; c < nc; ++c) z[c] = (double)expf((float)(z[c] - zmax));
    tot = np_sum(z, nc);
    for (c = 0; c < nc; ++c) z[c] = z[c] / tot;
    for (i = 0; i < sc_n_subtasks[a]; ++i) out[i] = 1.0;
    for (c = 0; c < nc; ++c) out[sc_e_cols[a][c]] = z[c] / sc_e_prior[a][c];
}

/* FrameTracker: predict, then update with the classification and the evidence terms (in
 * float, as run_prior; the likelihood is scaled by its largest term, which the
 * normalisation takes out again, so that no product of the joint belief underflows). */
static void run_tick(sc_state *s, int32_t n_pushed, const double *post, const double *emg,
                     const double *recent)
{
    const int32_t a = s->adl, n = sc_n_subtasks[a], nt = sc_t_nticks[a];
    const double *w = sc_t_weights[a];
    double prior[SC_MAX_SUB], belief[SC_MAX_SUB];
    float lik[SC_MAX_SUB], rows[SC_MAX_SUB], top = 0.0f, tot = 0.0f;
    int32_t i, d, cur;
    predict(s, n_pushed, prior);
    for (i = 0; i < n; ++i) {
        float l = (float)((post[i] > SC_PROB_FLOOR ? post[i] : SC_PROB_FLOOR) / sc_t_cprior[a][i]);
        if (w[0] != 0.0 && s->force >= 0) {
            /* the tables hold P(force state | sub-task) ** weight */
            l = l * (float)(sc_t_armed_on[a] && s->armed[i] ? sc_t_own[a][i][s->force]
                                                           : sc_t_force[a][i][s->force]);
        }
        if (w[1] != 0.0 && emg) l = l * pow_f(emg[i], w[1]);
        if (w[2] != 0.0 && s->held >= 0) l = l * (float)sc_t_held[a][i][s->held];  /* ** weight */
        if (w[3] != 0.0 && recent)
            l = l * pow_f((recent[i] > SC_PROB_FLOOR ? recent[i] : SC_PROB_FLOOR)
                          / sc_t_rprior[a][i], w[3]);
        lik[i] = l;
        if (l > top) top = l;
    }
    if (top > 0.0f && isfinite(top)) {
        for (i = 0; i < n; ++i) {
            lik[i] = lik[i] / top;
            rows[i] = sum_f(s->joint + i * nt, nt);
            tot += rows[i] * lik[i];
        }
        if (tot > 0.0f) {
            const float inv = 1.0f / tot;
            for (i = 0; i < n; ++i) {
                float *r = s->joint + i * nt;
                const float li = lik[i];
                for (d = 0; d < nt; ++d) r[d] = (r[d] * li) * inv;
            }
        }
    }
    for (i = 0; i < n; ++i) belief[i] = (double)sum_f(s->joint + i * nt, nt);
    cur = argmax_d(belief, n);
    if (s->current >= 0 && cur != s->current && s->started) {
        s->last = s->current;  /* the tracked sub-task changed: the one before is the last */
        s->last_conf = s->sub_conf;
    }
    s->started = 1;
    s->current = cur;
    if (sc_t_armed_on[a])
        for (i = 0; i < n; ++i) if (sc_t_letgo[a][i] == cur) s->armed[i] = 1;
    s->sub_conf = belief[cur];
    s->int_conf = prior[cur];
}

static void recognise_adl(sc_state *s)
{
    double p[SC_N_ADL], pa[SC_N_ADL];
    const double *acc = 0;
    int32_t i;
    sc_adl_proba(s, p);
    if (SC_ACC_ADL_MODEL >= 0 && s->n_emg >= SC_WINDOW && slot_proba(s, 2, pa) == SC_OK)
        acc = pa;
    i = filter_update(s, p, acc);
    if (i != s->adl) start_adl(s, i);
    s->adl_conf = s->adl_belief[i];
    if (!s->started) {
        /* no classification yet in this ADL: it is in its first sub-task (the DBN's initial) */
        const double *init = sc_t_initial[i];
        s->current = argmax_d(init, sc_n_subtasks[i]);
        s->sub_conf = s->int_conf = init[s->current];
    }
}

static void track_subtask(sc_state *s, int32_t n)
{
    const int32_t a = s->adl, r = sc_recent_model[a];
    double post[SC_MAX_SUB], emg[SC_MAX_SUB], recent[SC_MAX_SUB];
    int have_emg = SC_EMG_FRAMES > 0 && sc_e_ncls[a] > 0;
    int have_recent = r >= 0 && sc_t_weights[a][3] != 0.0;
    slot_proba(s, 0, post);
    if (have_emg) emg_likelihood(s, emg);
    if (have_recent) slot_proba(s, 1, recent);
    run_tick(s, n, post, have_emg ? emg : 0, have_recent ? recent : 0);
}

/* The session's schedule (control/_schedule.py) over n, the frames pushed since the windows
 * (re)started. */
static int adl_frame(int32_t n)
{
    if (n < SC_WARMUP) return 0;
    if (n < SC_WINDOW) return (n - SC_WARMUP) % SC_EVERY == 0;
    return (n - SC_WINDOW) % SC_ADL_EVERY == 0;
}

static int classifier_phase(int32_t n)
{
    return n >= SC_WINDOW && (n - SC_WINDOW) % SC_EVERY == SC_EVERY / 2;
}

/* Whether frame n queries the current ADL's sub-task classifier (Schedule.classifies, and
 * not before the ADL's refill frames have passed). */
static int queries(const sc_state *s, int32_t n)
{
    return classifier_phase(n) && !adl_frame(n) && n >= s->first_query;
}

/* A new ADL's refill before the first query of its streams, frame n not being that query:
 * the pending units spread over n and the frames after it without other heavy work than the
 * change watch (neither an ADL recognition nor the counting ahead of the query's left ends),
 * in shares of what they have to spare: two on a frame without heavy work (about 225,000
 * instructions of its own), one on a change-watch frame (about 450,000); the query counts
 * whatever is left. `mine` is frame n's share; a frame with none takes half when no frame
 * with a share comes before the query (the frame of the change). */
static int32_t fill_budget(const sc_state *s, int32_t n, int32_t mine)
{
    const int32_t pending = fill_left(s, 0) + fill_left(s, 1);
    int32_t f = n + 1, q, shares = mine;
    if (pending <= 0) return 0;
    while (!queries(s, f)) ++f;
    q = f;
    for (f = n + 1; f < q - 2; ++f) {
        if (adl_frame(f)) continue;
        if (f >= SC_WINDOW && (f - SC_WINDOW) % SC_EVERY == 0)
            shares += s->n_emg + (f - n) >= SC_WINDOW;  /* the watch (else it may recognise) */
        else
            shares += 2;
    }
    if (shares == 0) return q - n <= 3 ? pending / 2 : 0;
    return (int32_t)(((int64_t)pending * mine + shares - 1) / shares);
}

/* One pushed frame: the windows, then the heavy work the schedule gives it. */
static void advance(sc_state *s, const double *emg, const double *acc, int substituted,
                    int32_t *work)
{
    int32_t n, m, p = s->n_pushed % SC_WINDOW, ch, on_period, adl = s->adl, ahead = 0;
    sc_emg_push(s, emg);
    sc_acc_push(s, acc);
    /* the ADL stream now (the ADL recognition reads it); the current ADL's two after the
     * recognition, unless a new ADL refilled them with this frame already */
    slot_push(s, 2);
    s->n_held += substituted - s->held_flags[p];
    s->held_flags[p] = (uint8_t)substituted;
    if (SC_EMG_FRAMES > 0) {
        const float scale = (float)SC_EMG_SCALE;
        float *v = s->newest[s->n_pushed % SC_EMG_RING];
        for (ch = 0; ch < SC_N_CH; ++ch) {
            /* logf: the FPU's single precision (a double log is software on the M4); the
             * ring's sums of trunc(v 2^S) kept as the frame leaves and comes (exact) */
            s->emg_q[ch] -= (int32_t)(v[ch] * scale);
            v[ch] = logf((float)(emg[ch] > SC_EMG_FLOOR ? emg[ch] : SC_EMG_FLOOR));
            s->emg_q[ch] += (int32_t)(v[ch] * scale);
        }
    }
    n = ++s->n_pushed;
    m = s->n_emg;
    if (n < SC_WARMUP || s->n_held > SC_MAX_HELD) {
        slot_push(s, 0);
        slot_push(s, 1);
        return;
    }
    on_period = (n - SC_WINDOW) % SC_EVERY == 0;
    /* the ADL on its frames and on the partial windows after the change watch restarted the
     * EMG window (not on the frame after an ADL frame); between them the watch looks at the
     * newest frames for another ADL */
    if ((adl_frame(n) && m >= SC_EMG_MIN_FRAMES)
        || (SC_WINDOW <= n && 2 * SC_EMG_MIN_FRAMES <= m && m < SC_WINDOW && on_period
            && !adl_frame(n - 1))) {
        recognise_adl(s);
        *work |= 1;
    } else if (SC_WATCH_FRAMES > 0 && SC_WINDOW <= m && on_period) {
        *work |= 2;
        if (change_seen(s)) sc_emg_reset(s);
    }
    if (s->adl == adl) {
        slot_push(s, 0);
        slot_push(s, 1);
    }
    if (*work == 0 && s->run && !classifier_phase(n) && queries(s, n + 2)) {
        /* a frame without heavy work two frames before a classification (with SC_EVERY 3,
         * the one between a classification and the change watch): the next query's left
         * window ends now, from the frames they already have (precomputed, not deferred:
         * the query counts whatever this could not, and all of it if the ADL changes) */
        edge_ahead(s, 0, s->n_acc + 2, 0, SC_MAX_DIL);
        if (sc_recent_model[s->adl] >= 0 && sc_t_weights[s->adl][3] != 0.0)
            edge_ahead(s, 1, s->n_acc + 2, 0, SC_MAX_DIL);
        if (s->has_joint && !s->prior_ready) {
            /* the next tick's predict too: a function of the joint belief alone, which
             * nothing changes before that tick but a new ADL (that drops it) */
            run_prior(s, n + 2, s->prior_ahead);
            s->prior_ready = 1;
        }
        ahead = 1;
    } else if (*work == 0 && s->run && !classifier_phase(n) && classifier_phase(n + 2)
               && s->has_joint && !s->prior_ready) {
        /* two frames before an ADL recognition on a tick's frame, which skips the tick but
         * predicts (the clock of the durations): that predict now */
        run_prior(s, n + 2, s->prior_ahead);
        s->prior_ready = 1;
        ahead = 1;
    } else if ((*work & 1) && s->run && !classifier_phase(n) && queries(s, n + 2)) {
        /* an ADL recognition on the frame that counts ahead for the next tick: the predict
         * and the sub-task stream's first dilation's left ends now, its others on the next
         * frame (the change watch's) */
        if (s->has_joint && !s->prior_ready) {
            run_prior(s, n + 2, s->prior_ahead);
            s->prior_ready = 1;
        }
        edge_ahead(s, 0, s->n_acc + 2, 0, 1);
    } else if (!(*work & 1) && s->run && adl_frame(n - 1) && queries(s, n + 1)) {
        /* the frame before a tick, when the frame before it recognised the ADL (the change
         * watch's frame, or the last frame before the first full window): the rest of the
         * sub-task stream's left ends (the recent-motion stream's the tick counts), and the
         * predict if not made */
        edge_ahead(s, 0, s->n_acc + 1, 1, SC_MAX_DIL);
        if (s->has_joint && !s->prior_ready) {
            run_prior(s, n + 1, s->prior_ahead);
            s->prior_ready = 1;
        }
        ahead = 1;
    }
    if (s->run) {
        /* a new ADL's refill, counted on the frames before the first query of its streams */
        const int query = queries(s, n), free = !ahead && !query;
        const int32_t mine = free && *work == 0 ? 2 : free && *work == 2 ? 1 : 0;
        int32_t budget = query ? 0 : fill_budget(s, n, mine);
        if (mine == 0 && s->adl == adl) budget = 0;
        if (budget > 0 && (budget = fill_some(s, 0, budget)) > 0) fill_some(s, 1, budget);
    }
    if (n < SC_WINDOW || !s->run) return;
    if (queries(s, n)) {
        track_subtask(s, n);
        *work |= 4;
    } else if (classifier_phase(n) && s->started) {
        double prior[SC_MAX_SUB];
        predict(s, n, prior);  /* a skipped period: the clock of the durations keeps time */
    }
}

/* ActuationPolicy.decide: what is sent, and why when it is the safe actuation. */
static void decide(sc_state *s, int32_t faults, int32_t fs, sc_decision *out)
{
    int32_t adl = s->adl, cur = s->run ? s->current : -1, recalled = -1, safe, act;
    double rec_conf = 0.0;
    if (s->n_pushed < SC_WARMUP) faults |= SC_R_WARMING_UP;
    else if (s->n_held > SC_MAX_HELD) faults |= SC_R_DEGRADED_WINDOW;
    out->adl = adl;
    out->subtask = cur;
    out->last_subtask = s->run ? s->last : -1;
    out->adl_confidence = adl >= 0 ? s->adl_conf : 0.0;
    out->subtask_confidence = cur >= 0 ? s->sub_conf : 0.0;
    out->intent_confidence = cur >= 0 ? s->int_conf : 0.0;
    if (cur < 0 && !(faults & SC_R_WARMING_UP)) faults |= SC_R_NO_SUBTASK;
    if (cur >= 0 && fs >= 0) {
        /* the recall of (ADL, sub-task, force state), made at reset */
        const int16_t *r = s->recall[sc_r_row[adl][cur]][fs];
        recalled = r[0];
        rec_conf = (double)((r[2] < SC_R_DIM ? r[2] : SC_R_DIM) - r[1])
                   / (double)SC_R_DIM;
        if (!faults && (out->adl_confidence < SC_TH_ADL || out->subtask_confidence < SC_TH_SUB
                        || out->intent_confidence < SC_TH_INT || rec_conf < SC_TH_REC))
            faults |= SC_R_LOW_CONFIDENCE;
    }
    safe = faults != 0 || recalled < 0;
    if (safe) {
        /* warming up is the only fault and the hand touches nothing: the start actuation */
        act = faults == SC_R_WARMING_UP && SC_FIRST_ACT >= 0 && fs == 0 ? SC_FIRST_ACT
                                                                        : SC_SAFE_ACT;
    } else if (SC_PROTECT && (fs == 2 || fs == 3) && sc_p_opening[recalled]
               && (!sc_p_release[adl][cur] || out->subtask_confidence < SC_RELEASE_CONF)) {
        act = SC_SAFE_ACT;  /* never open a holding hand outside a confident release */
        faults |= SC_R_PROTECT_GRIP;
        safe = 1;
    } else {
        act = recalled;
    }
    out->actuation = act;
    out->safe = safe;
    out->reasons = faults;
    out->resting = 0;
    out->recalled = recalled;
    out->force_state = fs;
    out->recall_confidence = rec_conf;
}

int sc_step(sc_state *s, const double *emg, const double *acc, int32_t force_state,
            sc_decision *out)
{
    int32_t faults = 0, fs = force_state, why;
    int emg_ok, acc_ok, rc = SC_OK;
    out->work = 0;
    if (s->frame < 0x7FFFFFFF) s->frame += 1;
    /* 1. ingest: a bad sensor frame is not pushed (the last good one stands in for it) */
    emg_ok = finite3(emg, SC_N_CH);
    if (!emg_ok) {
        faults |= SC_R_NAN_EMG;
        rc = SC_E_NONFINITE;
    } else if ((why = check_emg(s, emg)) != 0) {
        faults |= why;
        emg_ok = 0;
    }
    acc_ok = finite3(acc, 3);
    if (!acc_ok) {
        faults |= SC_R_NAN_ACC;
        rc = SC_E_NONFINITE;
    } else if ((why = check_acc(s, acc)) != 0) {
        faults |= why;
        acc_ok = 0;
    }
    if (fs < 0 || fs >= 4) {
        faults |= SC_R_UNKNOWN_FORCE_STATE;
        fs = -1;
        if (rc == SC_OK) rc = SC_E_RANGE;
    }
    s->force = fs;
    s->hold_frames = fs == 2 || fs == 3 ? s->hold_frames + (s->hold_frames < SC_HOLD_CONFIRM)
                                        : 0;
    if (holding(s)) {
        s->held_ever = 1;
        if (s->run) s->held = 1;
    }
    if (SC_REST_ON) {
        if (rest_update(s, emg_ok ? emg : 0, fs > 0)) {
            /* the windows held the activity that ended; the empty hand at rest holds nothing */
            restart_windows(s);
            s->hold_frames = s->held_ever = 0;
        }
        if (s->resting) {
            if (faults) {
                decide(s, faults, fs, out);
            } else {
                out->actuation = SC_REST_ACT;
                out->safe = out->reasons = 0;
                out->resting = 1;
                out->adl = out->subtask = out->last_subtask = out->recalled = -1;
                out->force_state = fs;
                out->adl_confidence = out->subtask_confidence = 0.0;
                out->intent_confidence = out->recall_confidence = 0.0;
            }
            return rc;
        }
    }
    /* 2-4. push, schedule, recognise and track */
    if (emg_ok && acc_ok) {
        memcpy(s->good_emg, emg, sizeof s->good_emg);
        memcpy(s->good_acc, acc, sizeof s->good_acc);
        s->have_good = 1;
        advance(s, emg, acc, 0, &out->work);
    } else if (s->have_good) {
        advance(s, emg_ok ? emg : s->good_emg, acc_ok ? acc : s->good_acc, 1, &out->work);
    }
    /* 5. decide */
    decide(s, faults, fs, out);
    return rc;
}
