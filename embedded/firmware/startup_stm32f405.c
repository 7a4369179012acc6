/* startup_stm32f405.c: the minimal start-up of an STM32F405 (Cortex-M4F): vector table, FPU
 * enable, .data copy, .bss clear and stack painting, then main(). */
#include <stdint.h>

#include "semihost.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;
extern int main(void);

/** The word the stack is painted with at reset (its high-water mark is the first other word). */
#define STACK_PAINT 0xC5ACCE55u

void Reset_Handler(void);
void Fault_Handler(void);

/* The initial stack pointer, then the reset and exception handlers (no interrupts are used). */
__attribute__((section(".isr_vector"), used)) static const uint32_t kVectors[16] = {
    (uint32_t)&_estack,       (uint32_t)Reset_Handler, (uint32_t)Fault_Handler,
    (uint32_t)Fault_Handler, (uint32_t)Fault_Handler, (uint32_t)Fault_Handler,
    (uint32_t)Fault_Handler, 0,                       0,
    0,                        0,                       (uint32_t)Fault_Handler,
    (uint32_t)Fault_Handler, 0,                       (uint32_t)Fault_Handler,
    (uint32_t)Fault_Handler};

/** Bytes of the stack region ever written since reset (painted-stack high-water mark). */
uint32_t stack_high_water_bytes(void) {
  const uint32_t* p = &_sstack;
  while (p < &_estack && *p == STACK_PAINT) ++p;
  return (uint32_t)((const char*)&_estack - (const char*)p);
}

void Reset_Handler(void) {
  uint32_t* dst;
  const uint32_t* src;
  volatile uint32_t* const cpacr = (volatile uint32_t*)0xE000ED88u;
  uint32_t sp;
  /* Full access to CP10/CP11 (the FPU) before any floating-point instruction. */
  *cpacr |= 0xFu << 20;
  __asm__ volatile("dsb\n isb" ::: "memory");
  for (src = &_sidata, dst = &_sdata; dst < &_edata;) *dst++ = *src++;
  for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  for (dst = &_sstack; (uint32_t)dst < sp - 64u; ++dst) *dst = STACK_PAINT;
  semihost_exit(main() == 0);
}

void Fault_Handler(void) {
  semihost_puts("firmware: fault exception\n");
  semihost_exit(0);
}
