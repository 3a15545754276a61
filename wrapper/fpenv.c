/* Flush-to-zero for the duration of a SUNDIALS solve (see gelcollapse_sundials.h).
 *
 * Why: cells that empty decay towards zero through ever smaller positive values; once these are
 * subnormal every arithmetic operation on them takes a microcode assist (~100 cycles on x86),
 * which slows the whole solve (measured in the crate's report). FTZ/DAZ makes the hardware treat
 * them as zero. It is done in C because Rust deprecates _mm_setcsr; the change is thread-local,
 * is undone by gelc_fpenv_restore, and only replaces results below 2.2e-308 by zero, which is
 * well below every tolerance of the solvers. */
#include "gelcollapse_sundials.h"

#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#define GELC_FTZ_DAZ 0x8040u

unsigned int gelc_fpenv_flush_subnormals(void)
{
    unsigned int saved = _mm_getcsr();
    _mm_setcsr(saved | GELC_FTZ_DAZ);
    return saved;
}

void gelc_fpenv_restore(unsigned int saved) { _mm_setcsr(saved); }

int gelc_fpenv_supported(void) { return 1; }

#else

unsigned int gelc_fpenv_flush_subnormals(void) { return 0u; }

void gelc_fpenv_restore(unsigned int saved) { (void)saved; }

int gelc_fpenv_supported(void) { return 0; }

#endif
