/* Robot-independent names for the generated API: the build passes -DPVFC_ROBOT=<robot>,
 * -DPVFC_ROBOT_UPPER=<ROBOT> and -DPVFC_HEADER="<robot>_pvfc.h", so one driver serves every spec. */
#ifndef PVFC_ROBOT_H
#define PVFC_ROBOT_H

#include PVFC_HEADER

#define PVFC_CAT_(a, b) a##b
#define PVFC_CAT(a, b) PVFC_CAT_(a, b)
#define PVFC_SYM(suffix) PVFC_CAT(PVFC_ROBOT, suffix)
#define PVFC_MACRO(suffix) PVFC_CAT(PVFC_ROBOT_UPPER, suffix)

typedef PVFC_SYM(_real) pvfc_real;
typedef PVFC_SYM(_params) pvfc_params;
typedef PVFC_SYM(_state) pvfc_state;
typedef PVFC_SYM(_output) pvfc_output;

#define PVFC_NQ PVFC_MACRO(_NQ)
#define PVFC_NT PVFC_MACRO(_NT)
#define PVFC_NULL_SPACE_SEARCH PVFC_MACRO(_NULL_SPACE_SEARCH)
#define pvfc_params_default PVFC_SYM(_params_default)
#define pvfc_init PVFC_SYM(_pvfc_init)
#define pvfc_step PVFC_SYM(_pvfc_step)

/* One recorded sample: q[NQ] then dq[NQ], little-endian binary64 (numpy float64 rows). */
#define PVFC_STATE_WIDTH (2 * PVFC_NQ)
/* One replayed sample: T[NT], tau[NQ], gamma, status, as binary64 whatever the build's precision. */
#define PVFC_RESULT_WIDTH (PVFC_NT + PVFC_NQ + 2)

#endif /* PVFC_ROBOT_H */
