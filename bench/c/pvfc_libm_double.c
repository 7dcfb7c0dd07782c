/* Single-precision libm functions evaluated in double precision and rounded once to float, for a
 * libm-neutral comparison of float builds: linked into a replay (x86 and emulated Cortex-M4 alike), these
 * definitions take the place of the C library's own sinf, cosf, expf... (glibc's are almost always
 * correctly rounded, newlib's are off by one unit in the last place in about one result in ten), so that
 * any remaining difference between the two targets is the controller's arithmetic, not the libraries'.
 * The generated float build no longer calls sinf, cosf or expf (it has its own, in IEEE float arithmetic):
 * linked in, these must leave its results unchanged, which
 * bench/embedded.py's m4_emulation checks ("own_libm_bit_identical").
 * The double functions (glibc's and newlib's) agree to well under half a float ulp, so the rounded results
 * agree except on the rarest ties. The exact functions (sqrtf, fabsf, fminf, fmaxf) are left alone.
 * The calls go through volatile pointers so that the compiler cannot narrow (float)sin((double)x) back
 * into sinf(x). sincosf is here too: on glibc targets GCC merges sinf(x) and cosf(x) of one argument into
 * a sincosf call (-O2), which would bypass sinf and cosf. */
#include <math.h>

void sincosf(float x, float *s, float *c); /* a GNU extension: not declared by <math.h> under -std=c99 */

static double (*volatile d_sin)(double) = sin;
static double (*volatile d_cos)(double) = cos;
static double (*volatile d_tan)(double) = tan;
static double (*volatile d_asin)(double) = asin;
static double (*volatile d_acos)(double) = acos;
static double (*volatile d_atan)(double) = atan;
static double (*volatile d_atan2)(double, double) = atan2;
static double (*volatile d_exp)(double) = exp;
static double (*volatile d_log)(double) = log;
static double (*volatile d_pow)(double, double) = pow;
static double (*volatile d_sinh)(double) = sinh;
static double (*volatile d_cosh)(double) = cosh;
static double (*volatile d_tanh)(double) = tanh;

float sinf(float x) { return (float)d_sin((double)x); }
float cosf(float x) { return (float)d_cos((double)x); }
void sincosf(float x, float *s, float *c) {
    *s = (float)d_sin((double)x);
    *c = (float)d_cos((double)x);
}
float tanf(float x) { return (float)d_tan((double)x); }
float asinf(float x) { return (float)d_asin((double)x); }
float acosf(float x) { return (float)d_acos((double)x); }
float atanf(float x) { return (float)d_atan((double)x); }
float atan2f(float y, float x) { return (float)d_atan2((double)y, (double)x); }
float expf(float x) { return (float)d_exp((double)x); }
float logf(float x) { return (float)d_log((double)x); }
float powf(float x, float y) { return (float)d_pow((double)x, (double)y); }
float sinhf(float x) { return (float)d_sinh((double)x); }
float coshf(float x) { return (float)d_cosh((double)x); }
float tanhf(float x) { return (float)d_tanh((double)x); }
