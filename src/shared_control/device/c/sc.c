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

int32_t sc_hamming(const uint32_t *a, const uint32_t *b, int32_t n_words)
{
    int32_t d = 0, w;
    for (w = 0; w < n_words; ++w) d += popcount32(a[w] ^ b[w]);
    return d;
}

int32_t sc_state_bytes(void) { return (int32_t)sizeof(sc_state); }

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

/* The level of value v: floor(clip((v - low) * inv_span, 0, 1) * top + 0.5), as Python. */
static int32_t level_of(double v, double low, double inv_span, int32_t top)
{
    double f = (v - low) * inv_span;
    if (f < 0.0) f = 0.0;
    else if (f > 1.0) f = 1.0;
    return (int32_t)floor(f * (double)top + 0.5);
}

/* Bit-sliced carry-save counters: level k holds an accumulator word per hypervector word
 * (acc, bit k of each bit position's count) and at most one buffered row (buf) of weight 2^k.
 * A row arriving at a level with a buffered one goes through a full adder whose carry moves
 * to level k + 1, so each row costs about two full adds whatever the data (a binary counter
 * of rows); planes_finish resolves the buffers into a plain binary count. */
static void planes_clear(sc_state *s)
{
    memset(s->planes, 0, sizeof s->planes);
    memset(s->full, 0, sizeof s->full);
}

static void planes_push_at(sc_state *s, const uint32_t *x, int32_t k)
{
    int32_t w;
    uint32_t *cy = s->tmp[1];
    if (!s->full[k]) {
        memcpy(s->buf[k], x, sizeof(uint32_t) * SC_NW);
        s->full[k] = 1;
        return;
    }
    for (w = 0; w < SC_NW; ++w) {
        uint32_t a = s->planes[k][w], b = s->buf[k][w], c = x[w], t = a ^ b;
        s->planes[k][w] = t ^ c;
        cy[w] = (a & b) | (c & t);
    }
    s->full[k] = 0;
    for (++k; k < SC_PLANES; ++k) {
        if (!s->full[k]) {
            memcpy(s->buf[k], cy, sizeof(uint32_t) * SC_NW);
            s->full[k] = 1;
            return;
        }
        for (w = 0; w < SC_NW; ++w) {
            uint32_t a = s->planes[k][w], b = s->buf[k][w], c = cy[w], t = a ^ b;
            s->planes[k][w] = t ^ c;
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
            uint32_t a = s->planes[k][w], c = cy[w];
            if (s->full[k]) {
                uint32_t b = s->buf[k][w], t = a ^ b;
                s->planes[k][w] = t ^ c;
                cy[w] = (a & b) | (c & t);
            } else {
                s->planes[k][w] = a ^ c;
                cy[w] = a & c;
            }
        }
    }
}

/* out = bits whose count c has 2c > total, and the tie bits where 2c == total. */
static void planes_threshold(sc_state *s, int32_t total, const uint32_t *tie, uint32_t *out)
{
    int32_t w, p, k = total >> 1, even = !(total & 1);
    planes_finish(s);
    for (w = 0; w < SC_NW; ++w) {
        uint32_t gt = 0u, eq = 0xFFFFFFFFu;
        for (p = SC_PLANES - 1; p >= 0; --p) {
            uint32_t pw = s->planes[p][w];
            if ((k >> p) & 1) eq &= pw;
            else { gt |= eq & pw; eq &= ~pw; }
        }
        out[w] = even ? (gt | (eq & tie[w])) : gt;
    }
    if (SC_DIM & 31) out[SC_NW - 1] &= (1u << (SC_DIM & 31)) - 1u;
}

void sc_encode_frame(sc_state *s, const double *emg, uint32_t *out)
{
    int32_t j, total = 0;
    const int32_t top = SC_N_LEVELS - 1;
    planes_clear(s);
    for (j = 0; j < SC_N_CH; ++j) {
        double v = emg[j];
        int32_t q;
        if (SC_USE_MISSING && v == SC_MISSING) continue;
        q = level_of(v, sc_channel_low[j], sc_inv_span[j], top);
#if SC_ENCODER == 0
        if (q > 0) {
            planes_add(s, sc_channel_vectors[j], (uint32_t)q);
            total += q;
        }
#else
        {
            int32_t w;
            for (w = 0; w < SC_NW; ++w) s->tmp[1][w] = sc_channel_vectors[j][w] ^ sc_level_vectors[q][w];
            planes_add(s, s->tmp[1], 1u);
            total += 1;
        }
#endif
    }
#if SC_ENCODER == 0
    if (SC_ANCHOR_Q > 0) {
        planes_add(s, sc_anchor, (uint32_t)SC_ANCHOR_Q);
        total += SC_ANCHOR_Q;
    }
#endif
    planes_threshold(s, total, sc_spatial_tie, out);
}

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
    ngram_of(s, k, SC_NGRAM, s->tmp[0]);
    for (w = 0; w < SC_NW; ++w) {
        uint32_t xn = s->tmp[0][w], xo = k >= SC_N_NGRAMS ? s->grams[g][w] : 0u;
        int32_t base = w << 5;
        if (xn == xo) continue;
        for (b = 0; b < 32 && base + b < SC_DIM; ++b)
            s->counts[base + b] = (sc_count_t)(s->counts[base + b] + ((xn >> b) & 1u) - ((xo >> b) & 1u));
    }
    memcpy(s->grams[g], s->tmp[0], sizeof(uint32_t) * SC_NW);
    return SC_OK;
}

int sc_adl_vector(const sc_state *s, uint32_t *out)
{
    int32_t m = s->n_emg - SC_NGRAM + 1, w, b;
    if (m < 1) return SC_E_NOT_READY;
    if (m > SC_N_NGRAMS) m = SC_N_NGRAMS;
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

int sc_adl_distances(sc_state *s, int32_t *proto_dist, int32_t *adl_dist)
{
    int32_t p, a, best = -1, r = sc_adl_vector(s, s->tmp[0]);
    int32_t mins[SC_N_ADL];
    if (r != SC_OK) return r;
    for (a = 0; a < SC_N_ADL; ++a) mins[a] = SC_DIM + 1;
    for (p = 0; p < SC_N_PROTO; ++p) {
        int32_t d = sc_proto_present[p] ? sc_hamming(s->tmp[0], sc_protos[p], SC_NW) : SC_DIM;
        if (proto_dist) proto_dist[p] = d;
        if (d < mins[sc_proto_adl[p]]) mins[sc_proto_adl[p]] = d;
    }
    for (a = 0; a < SC_N_ADL; ++a) {
        if (adl_dist) adl_dist[a] = mins[a];
        if (best < 0 || mins[a] < mins[best]) best = a;
    }
    return best;
}

int sc_adl_proba(sc_state *s, double *proba)
{
    int32_t a, d[SC_N_ADL];
    double zmax = -1e300, tot = 0.0;
    int r = sc_adl_distances(s, 0, d);
    if (r < 0) return r;
    for (a = 0; a < SC_N_ADL; ++a) {
        proba[a] = (1.0 - (double)d[a] / (double)SC_DIM) / SC_ADL_TEMPERATURE;
        if (proba[a] > zmax) zmax = proba[a];
    }
    for (a = 0; a < SC_N_ADL; ++a) { proba[a] = exp(proba[a] - zmax); tot += proba[a]; }
    for (a = 0; a < SC_N_ADL; ++a) proba[a] /= tot;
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

int sc_rocket_window(sc_state *s, int32_t model, const double *win, int32_t n,
                     float *features, float *scores, float *proba)
{
    const sc_rocket_model *m;
    int32_t j, k, ch, t, comb = 0, cstart = 0, fstart = 0, o, n_in;
    if (model < 0 || model >= SC_N_ROCKET) return SC_E_RANGE;
    m = &sc_rockets[model];
    if (n != m->window || n > SC_ACC_RING) return SC_E_RANGE;
    if (!finite3(win, m->n_axes * n)) return SC_E_NONFINITE;
    derive(s, m, win, n);
    n_in = m->n_in;
    for (j = 0; j < m->n_dil; ++j) {
        int32_t d = m->dil[j], pad = (8 * d) / 2, nf = m->nfpd[j];
        /* C_alpha = -X summed over the 9 taps (in Python's order: -4d..-1d, then +1d..+4d),
         * and G = 3X with 4d zeros either side (a tap outside the window adds 0) */
        for (ch = 0; ch < n_in; ++ch) {
            const float *x = s->x[ch];
            float *ca = s->ca[ch], *gp = s->g[ch];
            int32_t g;
            for (t = 0; t < n; ++t) ca[t] = -x[t];
            for (g = 4; g >= 1; --g)
                for (t = g * d; t < n; ++t) ca[t] = ca[t] + -x[t - g * d];
            for (g = 1; g <= 4; ++g)
                for (t = 0; t < n - g * d; ++t) ca[t] = ca[t] + -x[t + g * d];
            for (t = 0; t < 4 * d; ++t) gp[t] = gp[n + 4 * d + t] = 0.0f;
            for (t = 0; t < n; ++t) gp[4 * d + t] = 3.0f * x[t];
        }
        for (k = 0; k < 84; ++k) {
            int32_t nc = m->ncpc[comb], p1 = ((j % 2) + k) % 2, lo, hi, f;
            const int32_t *chs = m->cidx + cstart;
            const int32_t o0 = sc_kernel_idx[k][0] * d, o1 = sc_kernel_idx[k][1] * d,
                          o2 = sc_kernel_idx[k][2] * d;
            for (ch = 0; ch < nc; ++ch) {
                const float *ca = s->ca[chs[ch]], *gp = s->g[chs[ch]];
                const float *g0 = gp + o0, *g1 = gp + o1, *g2 = gp + o2;
                float *c = s->c;
                if (ch == 0)
                    for (t = 0; t < n; ++t) c[t] = ((ca[t] + g0[t]) + g1[t]) + g2[t];
                else
                    for (t = 0; t < n; ++t) c[t] = c[t] + (((ca[t] + g0[t]) + g1[t]) + g2[t]);
            }
            lo = p1 == 0 ? 0 : pad;
            hi = p1 == 0 ? n : n - pad;
            for (f = 0; f < nf; ++f) {
                float b = m->bias[fstart + f], v;
                int32_t cnt = 0;
                for (t = lo; t < hi; ++t) cnt += s->c[t] > b;
                /* float32(cnt / len) as numpy's mean gives it: a float32 division of these
                 * small integers rounds the same (checked for every len <= 4096); kept as
                 * the exact integer F of F 2^-30 for the linear map */
                v = (float)cnt / (float)(hi - lo);
                s->fixed[fstart + f] = (int32_t)(v * 1073741824.0f);
                if (features) features[fstart + f] = v;
            }
            fstart += nf;
            cstart += nc;
            ++comb;
        }
    }
    /* the linear map (standardisation folded in) in fixed point: feature f = F 2^-30 exactly
     * (a float32 in [0, 1]), weight w = W 2^-t, accumulated in int64 units of 2^-(30+t-16) */
    {
        float z[SC_MAX_OUTPUTS + 1], zmax, tot = 0.0f;
        int32_t nz;
        for (o = 0; o < m->n_out; ++o) {
            int64_t acc = m->offset[o];
            const int32_t *w = m->weight + o;
            for (k = 0; k < m->n_feat; ++k)
                acc += ((int64_t)s->fixed[k] * (int64_t)w[k * m->n_out]) >> 16;
            z[o] = (float)((double)acc * m->unit);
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
        zmax = z[0] / m->temperature;
        for (o = 0; o < nz; ++o) { z[o] = z[o] / m->temperature; if (z[o] > zmax) zmax = z[o]; }
        for (o = 0; o < nz; ++o) { z[o] = expf(z[o] - zmax); tot += z[o]; }
        for (o = 0; o < m->n_labels; ++o) proba[o] = 0.0f;
        for (o = 0; o < nz; ++o) proba[m->cols[o]] = z[o] / tot;
    }
    return SC_OK;
}

int sc_rocket(sc_state *s, int32_t model, float *features, float *scores, float *proba)
{
    const sc_rocket_model *m;
    int32_t n, a, t, f0;
    if (model < 0 || model >= SC_N_ROCKET) return SC_E_RANGE;
    m = &sc_rockets[model];
    n = m->window;
    if (s->n_acc < n) return SC_E_NOT_READY;
    f0 = s->n_acc - n;
    for (a = 0; a < 3; ++a)
        for (t = 0; t < n; ++t) s->win[a * n + t] = s->acc[(f0 + t) % SC_ACC_RING][a];
    return sc_rocket_window(s, model, s->win, n, features, scores, proba);
}

int sc_acc_push(sc_state *s, const double *acc)
{
    if (!finite3(acc, 3)) return SC_E_NONFINITE;
    memcpy(s->acc[s->n_acc % SC_ACC_RING], acc, sizeof(double) * 3);
    s->n_acc += 1;
    return SC_OK;
}

/* ------------------------------------------------------------------ recall */

int sc_recall(int32_t adl, int32_t subtask, int32_t force_state, int32_t *d1, int32_t *d2)
{
    int32_t row, p, f, j, w, best = -1, b1 = 1 << 30, b2 = 1 << 30;
    if (adl < 0 || adl >= SC_N_ADL || subtask < 0 || subtask >= sc_n_subtasks[adl]
        || force_state < 0 || force_state >= 4) return SC_E_RANGE;
    row = sc_r_row[adl][subtask];
    p = sc_r_route_pv[row][force_state];
    f = sc_r_route_f[row][force_state];
    for (j = 0; j < SC_N_ACT; ++j) {
        int32_t d = 0;
        for (w = 0; w < SC_R_NW; ++w)
            d += popcount32(sc_r_pvs[p][w] ^ sc_r_keys[row][w] ^ sc_r_forces[f][w] ^ sc_r_act[j][w]);
        if (d < b1) { b2 = b1; b1 = d; best = j; }
        else if (d < b2) b2 = d;
    }
    if (d1) *d1 = b1;
    if (d2) *d2 = b2;
    return best;
}

/* ------------------------------------------------------------------ the frame */

void sc_emg_reset(sc_state *s)
{
    s->n_emg = 0;
    memset(s->counts, 0, sizeof s->counts);
}

void sc_reset(sc_state *s)
{
    memset(s, 0, sizeof *s);
    s->adl = s->subtask = s->adl_distance = -1;
}

/* The session's schedule (control/_schedule.py) over n, the frames pushed since the start. */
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

static int32_t argmax_f(const float *p, int32_t n)
{
    int32_t i, best = 0;
    for (i = 1; i < n; ++i) if (p[i] > p[best]) best = i;
    return best;
}

int sc_step(sc_state *s, const double *emg, const double *acc, int32_t force_state,
            sc_decision *out)
{
    int32_t n;
    out->adl = out->subtask = out->actuation = -1;
    out->adl_distance = out->recall_d1 = out->recall_d2 = -1;
    out->work = 0;
    if (force_state < 0 || force_state >= 4) return SC_E_RANGE;
    if (!finite3(emg, SC_N_CH) || !finite3(acc, 3)) return SC_E_NONFINITE;
    sc_emg_push(s, emg);
    sc_acc_push(s, acc);
    n = s->n_acc;
    if (n < SC_WARMUP) return SC_E_NOT_READY;
    /* the heavy work of this frame, one thing at a time as in the Python session */
    if (adl_frame(n) && s->n_emg >= SC_EMG_MIN_FRAMES) {
        int32_t d[SC_N_ADL];
        float p[SC_N_ADL];
        s->adl = sc_adl_distances(s, 0, d);
        s->adl_distance = d[s->adl];
        if (SC_ACC_ADL_MODEL >= 0 && s->n_emg >= SC_WINDOW)
            sc_rocket(s, SC_ACC_ADL_MODEL, 0, 0, p);
        out->work |= 1;
    } else if (n >= SC_WINDOW && s->adl >= 0) {
        if ((n - SC_WINDOW) % SC_EVERY == 0 && s->n_emg >= SC_EMG_MIN_FRAMES) {
            double p_last[SC_MAX_SUB];
            sc_indicator(s, s->adl, 0, p_last);
            out->work |= 2;
        }
        if (classifier_phase(n)) {
            float p[SC_MAX_SUB];
            int32_t r = sc_recent_model[s->adl];
            sc_rocket(s, sc_subtask_model[s->adl], 0, 0, p);
            s->subtask = argmax_f(p, sc_n_subtasks[s->adl]);
            if (r >= 0) sc_rocket(s, r, 0, 0, p);
            out->work |= 4;
        }
    }
    out->adl = s->adl;
    out->adl_distance = s->adl_distance;
    if (s->adl >= 0 && s->subtask >= 0 && s->subtask < sc_n_subtasks[s->adl]) {
        out->subtask = s->subtask;
        out->actuation = sc_recall(s->adl, s->subtask, force_state, &out->recall_d1,
                                   &out->recall_d2);
    }
    return SC_OK;
}
