/* shared-control device library: the fitted controller's layer-1 and layer-3 kernels in C99.
 *
 * Generated tables live in sc_model.c / sc_model.h (written by `shared-control export`);
 * this header and sc.c are the same for every model. No dynamic allocation; the only headers
 * used are <stdint.h>, <string.h> and <math.h>.
 *
 * Hypervectors are packed 32-bit words: bit i of a vector is bit (i % 32) of word i / 32
 * (the low and high halves of the Python package's uint64 words, in that order).
 */
#ifndef SC_H
#define SC_H

#include <stdint.h>
#include "sc_model.h"

#if SC_N_NGRAMS <= 255
typedef uint8_t sc_count_t;
#else
typedef uint16_t sc_count_t;
#endif

/* Everything that changes from frame to frame: one struct, its size a compile-time constant
 * (SC_STATE_BYTES in sc_model.h is sizeof(sc_state) as the export computed it for the host). */
typedef struct {
    int32_t n_emg;                                 /* EMG frames pushed since the last reset */
    int32_t n_acc;                                 /* accelerometer frames pushed */
    int32_t adl, subtask, adl_distance;            /* the latest recognition and classification */
    uint32_t spatial[SC_SPATIAL_RING][SC_NW];      /* the newest spatial vectors, frame f in slot f % ring */
    uint32_t grams[SC_N_NGRAMS][SC_NW];            /* the n-grams of the ADL window (ring) */
    sc_count_t counts[SC_DIM];                     /* per bit: n-grams of the window with it set */
    double acc[SC_ACC_RING][3];                    /* the newest accelerometer frames, frame f in slot f % ring */
    /* scratch (kept in the state so the library holds no static data) */
    uint32_t planes[SC_PLANES][SC_NW];
    uint32_t buf[SC_PLANES][SC_NW];
    uint8_t full[SC_PLANES];
    uint32_t tmp[2][SC_NW];
    double win[3 * SC_ACC_RING];
    double cum[2][SC_ACC_RING + 1];
    float x[SC_MAX_IN][SC_ACC_RING];
    float ca[SC_MAX_IN][SC_ACC_RING];
    float g[SC_MAX_IN][SC_G_LEN];
    float c[SC_ACC_RING];
    int32_t fixed[SC_MAX_FEATURES];
} sc_state;

/* What sc_step decided this frame: the ADL of the latest recognition (on the session's
 * schedule: control/_schedule.py), the arg max of the latest sub-task classification and
 * layer 3's recall of the two with the force state. The trackers, the DBN and the actuation
 * policy of ControllerSession.step are not in this library yet (docs/device.md). */
/* What sc_step decided this frame (indices: ADL into sc_adl_names, sub-task into that ADL's
 * sub-task names in the profile's order, actuation into sc_actuation_names; -1 = none). */
typedef struct {
    int32_t adl;            /* ADL of the nearest prototype (-1 before the first n-gram) */
    int32_t adl_distance;   /* its Hamming distance, bits */
    int32_t subtask;        /* arg max of the ADL's sub-task classifier (-1: window not full) */
    int32_t actuation;      /* layer 3's recall of (adl, subtask, force state) */
    int32_t recall_d1;      /* recall's two smallest distances, bits */
    int32_t recall_d2;
    int32_t work;           /* what ran this frame: 1 ADL recognition, 2 indicator, 4 sub-task */
} sc_decision;

/* Errors returned as negative codes. */
#define SC_OK 0
#define SC_E_NONFINITE (-1)   /* a NaN or infinite sensor value */
#define SC_E_RANGE (-2)       /* an index (ADL, sub-task, force state, model) out of range */
#define SC_E_NOT_READY (-3)   /* not enough frames pushed yet */

void sc_reset(sc_state *s);
void sc_emg_reset(sc_state *s);
int sc_step(sc_state *s, const double *emg, const double *acc, int32_t force_state,
            sc_decision *out);

/* The parts, for tests and for a firmware that schedules its own work. */
int sc_emg_push(sc_state *s, const double *emg);
int sc_acc_push(sc_state *s, const double *acc);
void sc_encode_frame(sc_state *s, const double *emg, uint32_t *out);
int sc_adl_vector(const sc_state *s, uint32_t *out);
int sc_adl_distances(sc_state *s, int32_t *proto_dist, int32_t *adl_dist);
int sc_adl_proba(sc_state *s, double *proba);
int sc_indicator(sc_state *s, int32_t adl, int32_t *dist, double *p_last);
int sc_rocket_window(sc_state *s, int32_t model, const double *window, int32_t n_frames,
                     float *features, float *scores, float *proba);
int sc_rocket(sc_state *s, int32_t model, float *features, float *scores, float *proba);
int sc_recall(int32_t adl, int32_t subtask, int32_t force_state, int32_t *d1, int32_t *d2);
int32_t sc_hamming(const uint32_t *a, const uint32_t *b, int32_t n_words);
int32_t sc_state_bytes(void);

#endif
