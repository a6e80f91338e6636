/* shared-control device library: a fitted controller's session (ControllerSession.step) in C99.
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
#if SC_WB_WIDE
typedef uint32_t sc_wsum_t;
#else
typedef uint16_t sc_wsum_t;
#endif

/* Everything that changes from frame to frame: one struct, its size a compile-time constant
 * (SC_STATE_BYTES in sc_model.h is sizeof(sc_state) as the export computed it for the host).
 * The fields are ordered by alignment (ints, doubles, words, bytes), so that what the export
 * computes is what the compiler lays out. */
typedef struct {
    /* the stream, as ControllerSession keeps it */
    int32_t frame;          /* sc_step calls since sc_reset */
    int32_t n_emg;          /* EMG frames in the encoder since it (re)started */
    int32_t n_acc;          /* accelerometer frames pushed since sc_reset (the ring's clock) */
    int32_t n_pushed;       /* frames pushed since the windows (re)started: the schedule's n */
    int32_t n_held;         /* substituted frames among the newest window of frames */
    int32_t have_good;      /* a frame with both sensors good since the windows restarted */
    int32_t force;          /* this frame's checked force state (-1: unknown) */
    int32_t hold_frames;    /* consecutive frames in a held force state */
    int32_t held_ever;      /* a hold confirmed since the stream (or the activity) began */
    int32_t repeats;        /* consecutive bit-identical EMG frames (the stuck check) */
    int32_t have_prev_emg, have_prev_acc;
    int32_t rest_n, rest_pos, rest_contact, resting;   /* the rest watch */
    int32_t adl;            /* the tracked ADL (-1: none) */
    int32_t run;            /* a sub-task run exists (it starts with the ADL) */
    int32_t started, current, last, held, has_joint;   /* the run: FrameTracker's state */
    int32_t prior_ready;    /* prior_ahead holds the next tick's predict (joint already moved) */
    int32_t first_query;    /* n before which the ADL's sub-task classifier waits (its refill) */
    double adl_conf, sub_conf, int_conf, last_conf;
    double adl_belief[SC_N_ADL];                   /* the ADL filter's belief */
    double prior_ahead[SC_MAX_SUB];                /* the predict made ahead: P(sub-task) */
    float joint[SC_MAX_SUB * SC_N_TICKS];          /* P(sub-task, ticks spent in it), row-major */
    float row[SC_N_TICKS];                         /* scratch of the duration model */
    double good_emg[SC_N_CH], good_acc[3];         /* the last frame whose sensors were good */
    double prev_emg[SC_N_CH], prev_acc[3];         /* the sensor checks' references */
    double rest_levels[SC_REST_RING];              /* mean EMG levels of the newest frames */
    float newest[SC_EMG_RING][SC_N_CH];            /* log(max(emg, floor)) of the newest frames (logf) */
    int32_t emg_q[SC_N_CH];                        /* per channel: sum of trunc(newest 2^S) over the ring */
    double acc[SC_ACC_RING][3];                    /* the newest accelerometer frames, frame f in slot f % ring */
    /* scratch (kept in the state so the library holds no static data) */
    double win[3 * SC_ACC_RING];
    double cum[2][SC_ACC_RING + 1];
    uint32_t spatial[SC_SPATIAL_RING][SC_NW];      /* the newest spatial vectors, frame f in slot f % ring */
    uint32_t grams[SC_N_NGRAMS][SC_NW];            /* the n-grams of the ADL window (ring) */
    uint32_t wplanes[SC_WATCH_PLANES][SC_NW];      /* bit p of the change watch's n-gram counts */
    union {  /* two scratches never in use at once */
        struct {  /* the bit-sliced counters of a bundle */
            uint32_t planes[SC_PLANES][SC_NW];
            uint32_t buf[SC_PLANES][SC_NW];
        } hv;
        struct {  /* MiniRocket outputs of a run of positions (a query, a refill) */
            float x3[SC_MAX_IN][SC_ACC_RING + 8 * SC_MAX_DIL];  /* 3 x of the taps, 0 beyond */
            float alpha[SC_MAX_IN][SC_ACC_RING];
            float out[SC_ACC_RING];
        } mr;
    } u;
    uint32_t tmp[2][SC_NW];
    float x[SC_MAX_IN][SC_ACC_RING];               /* a window's derived channels */
    float zr[SC_ACC_RING][9];                      /* the stream's: raw, moving std, jerk of each axis */
    int32_t fixed[SC_MAX_FEATURES];
    /* the three MiniRocket streams: sub-task, recent motion (the current ADL's), ADL */
    int32_t slot_model[3], slot_start[3];
    int32_t edge_model[2], edge_s0[2], edge_mask[2];  /* what edge0/1 hold: model, window start, dilations */
    int32_t pend_lo[2][SC_MAX_DIL], pend_hi[2][SC_MAX_DIL];  /* slots 0/1: a refill still to count */
    uint32_t bits0[SC_S0_RING * SC_S0_FW];         /* per cached position: its comparison bits */
    uint32_t bits1[SC_S1_RING * SC_S1_FW];
    uint32_t bits2[SC_S2_RING * SC_S2_FW];
    uint16_t cnt0[SC_S0_F], cnt1[SC_S1_F], cnt2[SC_S2_F];   /* their sums over the window */
    uint16_t edge0[SC_S0_F], edge1[SC_S1_F];       /* counted ahead: the next query's left-end positions */
    int16_t recall[SC_R_NSUB][4][3];               /* every query's recall (sc_reset): actuation, d1, d2 */
    sc_wsum_t wsum[SC_WB_ENTRIES];    /* scratch: a frame's level sums of every block of inputs */
    sc_count_t counts[SC_DIM];                     /* per bit: n-grams of the window with it set */
    uint8_t full[SC_PLANES];
    uint8_t armed[SC_MAX_SUB];                     /* let-go sub-tasks whose grip no longer counts */
    uint8_t held_flags[SC_WINDOW];                 /* which of the window's frames were substituted */
    uint8_t dirty[SC_ACC_RING];                    /* scratch: window frames whose moving std differs */
} sc_state;

/* What sc_step decided this frame, as ControllerSession.step's Decision (indices: ADL into
 * sc_adl_names, sub-task into that ADL's sub-task names in the profile's order, actuation
 * into sc_actuation_names; -1 = none). */
typedef struct {
    int32_t actuation;      /* what to send (always one: the safe, start or rest one at worst) */
    int32_t safe;           /* 1: the safe (or start) actuation went instead of the recalled one */
    int32_t reasons;        /* SC_R_* bits of the faults (0 when not safe) */
    int32_t resting;        /* 1: at rest between activities (the rest actuation, not safe) */
    int32_t adl;            /* the tracked ADL */
    int32_t subtask;        /* the tracked current sub-task */
    int32_t last_subtask;   /* the tracked previous sub-task */
    int32_t recalled;       /* layer 3's actuation, even when not sent */
    int32_t force_state;    /* the checked force state */
    int32_t work;           /* heavy work of this frame: 1 ADL recognition, 2 change watch, 4 sub-task */
    double adl_confidence, subtask_confidence, intent_confidence, recall_confidence;
} sc_decision;

/* Errors returned as negative codes. */
#define SC_OK 0
#define SC_E_NONFINITE (-1)   /* a NaN or infinite sensor value */
#define SC_E_RANGE (-2)       /* an index (ADL, sub-task, force state, model) out of range */
#define SC_E_NOT_READY (-3)   /* not enough frames pushed yet */

/* The fail-safe reasons of a decision (Decision.reason, control.REASONS), as bits. */
#define SC_R_WARMING_UP 0x1
#define SC_R_NAN_EMG 0x2
#define SC_R_IMPLAUSIBLE_EMG 0x4
#define SC_R_STUCK_EMG 0x8
#define SC_R_NAN_ACC 0x10
#define SC_R_IMPLAUSIBLE_ACC 0x20
#define SC_R_UNKNOWN_FORCE_STATE 0x40
#define SC_R_DEGRADED_WINDOW 0x80
#define SC_R_NO_SUBTASK 0x100
#define SC_R_PROTECT_GRIP 0x200
#define SC_R_LOW_CONFIDENCE 0x400

/* A new stream (ControllerSession.reset), and a restart of the EMG window only. */
void sc_reset(sc_state *s);
void sc_emg_reset(sc_state *s);
/* One 50 ms frame: 59 MAV values, 3 axes in g, the force state's index in FORCE_STATES.
 * Always fills *out (a bad frame: the safe actuation and its reason); returns SC_OK, or
 * SC_E_NONFINITE / SC_E_RANGE for a non-finite value / an unknown force state. */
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
int sc_rocket_proba(sc_state *s, int32_t model, double *proba);
int sc_stream_features(sc_state *s, int32_t slot, float *features);
int32_t sc_stream_edges(const sc_state *s, int32_t slot);
int32_t sc_stream_pending(const sc_state *s, int32_t slot);
int sc_recall(int32_t adl, int32_t subtask, int32_t force_state, int32_t *d1, int32_t *d2);
int32_t sc_hamming(const uint32_t *a, const uint32_t *b, int32_t n_words);
int32_t sc_state_bytes(void);

#endif
