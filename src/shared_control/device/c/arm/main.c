/* Runs the equivalence vectors (vectors.h) through the library on the device and prints the
 * decisions, and counts the instructions of one decision with SysTick under QEMU -icount. */
#include <stdint.h>
#include <string.h>

#include "sc.h"
#include "vectors.h"

void sc_puts(const char *s);

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static sc_state state;
static char line[256];
static int pos;

static void put_int(int64_t v)
{
    char buf[24];
    int n = 0;
    uint64_t u = v < 0 ? (uint64_t)(-v) : (uint64_t)v;
    if (v < 0) line[pos++] = '-';
    do { buf[n++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u);
    while (n) line[pos++] = buf[--n];
    line[pos++] = ' ';
}

static void put_str(const char *s) { while (*s) line[pos++] = *s++; line[pos++] = ' '; }
static void flush(void) { line[pos++] = '\n'; line[pos] = 0; sc_puts(line); pos = 0; }

static void tick_start(void) { SYST_RVR = 0x00FFFFFFu; SYST_CVR = 0; SYST_CSR = 5u; }
static uint32_t tick_now(void) { return SYST_CVR; }
static uint32_t ticks_since(uint32_t t0) { return (t0 - tick_now()) & 0x00FFFFFFu; }

/* A loop of a known instruction count, to calibrate ticks per instruction. */
static void known_loop(uint32_t n)
{
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
}

/* The heaviest frame: every kernel of the library once (more than any frame of a session). */
static void full_decision(const double *emg, const double *acc, int32_t fs)
{
    int32_t adl, dist[SC_N_PROTO];
    double p[SC_MAX_SUB];
    float proba[SC_MAX_SUB > SC_N_ADL ? SC_MAX_SUB : SC_N_ADL];
    sc_emg_push(&state, emg);
    sc_acc_push(&state, acc);
    adl = sc_adl_distances(&state, dist, 0);
    sc_indicator(&state, adl, 0, p);
    sc_rocket(&state, sc_subtask_model[adl], 0, 0, proba);
    if (sc_recent_model[adl] >= 0) sc_rocket(&state, sc_recent_model[adl], 0, 0, proba);
    if (SC_ACC_ADL_MODEL >= 0) sc_rocket(&state, SC_ACC_ADL_MODEL, 0, 0, proba);
    sc_recall(adl, 0, fs, 0, 0);
}

int main(void)
{
    int32_t f;
    uint32_t t0, cal, t_step = 0, t_full = 0;
    sc_decision d;
    tick_start();
    t0 = tick_now();
    known_loop(1000000u);
    cal = ticks_since(t0);
    put_str("calibration");
    put_int(2000000);
    put_int((int64_t)cal);
    flush();
    sc_reset(&state);
    for (f = 0; f < SCV_N_FRAMES; ++f) {
        int r;
        t0 = tick_now();
        r = sc_step(&state, scv_emg[f], scv_acc[f], scv_force[f], &d);
        t_step = ticks_since(t0);
        put_str("frame");
        put_int(f); put_int(r); put_int(d.adl); put_int(d.subtask); put_int(d.last_subtask);
        put_int(d.actuation); put_int(d.safe); put_int(d.reasons); put_int(d.resting);
        put_int(d.recalled); put_int(d.work); put_int((int64_t)t_step);
        flush();
    }
    t0 = tick_now();
    full_decision(scv_emg[SCV_N_FRAMES - 1], scv_acc[SCV_N_FRAMES - 1], scv_force[SCV_N_FRAMES - 1]);
    t_full = ticks_since(t0);
    put_str("full_decision");
    put_int((int64_t)t_full);
    flush();
    put_str("state_bytes");
    put_int((int64_t)sizeof(sc_state));
    flush();
    return 0;
}
