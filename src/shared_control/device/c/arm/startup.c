/* Minimal start-up for the emulated Cortex-M4 (mps2-an386) and semihosting output. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void sc_reset_handler(void);
void sc_semihost_exit(int code);

static void sc_default_handler(void)
{
    sc_semihost_exit(3);
}

__attribute__((section(".vectors"), used))
static const void *const sc_vectors[16] = {
    &_estack, (const void *)sc_reset_handler, (const void *)sc_default_handler,
    (const void *)sc_default_handler, (const void *)sc_default_handler,
    (const void *)sc_default_handler, (const void *)sc_default_handler, 0, 0, 0, 0,
    (const void *)sc_default_handler, (const void *)sc_default_handler, 0,
    (const void *)sc_default_handler, (const void *)sc_default_handler};

static int semihost(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void sc_puts(const char *s) { semihost(0x04, s); }

void sc_semihost_exit(int code)
{
    /* SYS_EXIT_EXTENDED: ADP_Stopped_ApplicationExit with a code */
    uint32_t block[2] = {0x20026u, (uint32_t)code};
    semihost(0x20, block);
    for (;;) { }
}

void sc_reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss; ++dst) *dst = 0;
    /* enable the FPU (CP10, CP11 full access) */
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20);
    __asm__ volatile("dsb\n isb");
    sc_semihost_exit(main());
}
