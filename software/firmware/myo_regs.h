/* Per-motor MyoControl register access, shared by myo.c (console) and pl_cn.c (POWERLINK CN).
 *
 * Per-motor registers are arrays laid out one copy after the other: motor m's copy of REG is
 * at CSR_MYOCONTROL_<REG>0_ADDR (LiteX's csr.h) + m * MYOCONTROL_<REG>_STRIDE, with count,
 * stride and field positions from the generated roboy/myocontrol_regs.h (both come from
 * cores/myocontrol/regs.py, the one register map). Only for builds with MyoControl. */
#ifndef MYO_REGS_H
#define MYO_REGS_H
#include <generated/csr.h>

#ifdef CSR_MYOCONTROL_BASE
#include <stdint.h>
#include <roboy/myocontrol_regs.h>

#define MYO_NMOTORS MYOCONTROL_SETPOINT_COUNT
#define MYO_NBUSES MYOCONTROL_BUS_RATE_COUNT

#define MADDR(REG, m) (CSR_MYOCONTROL_##REG##0_ADDR + (m) * MYOCONTROL_##REG##_STRIDE)
#define MRD(REG, m) csr_read_simple(MADDR(REG, m))
#define MWR(REG, m, v) csr_write_simple((v), MADDR(REG, m))
#define FIELD(v, REG, F) \
	(((v) >> MYOCONTROL_##REG##_##F##_OFFSET) & ((1u << MYOCONTROL_##REG##_##F##_SIZE) - 1))
#define PUT(v, REG, F, x) \
	(((v) & ~(((1u << MYOCONTROL_##REG##_##F##_SIZE) - 1) << MYOCONTROL_##REG##_##F##_OFFSET)) | \
	 (((uint32_t)(x) & ((1u << MYOCONTROL_##REG##_##F##_SIZE) - 1)) << MYOCONTROL_##REG##_##F##_OFFSET))
#endif /* CSR_MYOCONTROL_BASE */
#endif /* MYO_REGS_H */
