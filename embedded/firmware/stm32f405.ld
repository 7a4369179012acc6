/* STM32F405RG (Cortex-M4F): 1 MB flash at 0x08000000, 128 KB SRAM (SRAM1 + SRAM2) at 0x20000000
 * and 64 KB core-coupled RAM at 0x10000000 (192 KB in all). The firmware uses flash and SRAM;
 * the stack is the top _stack_size bytes of SRAM and is painted at reset so that its high-water
 * mark can be measured. */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
  CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

_stack_size = 16K;
_estack = ORIGIN(SRAM) + LENGTH(SRAM);
_sstack = _estack - _stack_size;

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

  .text :
  {
    *(.text*)
    *(.rodata*)
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

  _sidata = LOADADDR(.data);
  .data :
  {
    _sdata = .;
    *(.data*)
    . = ALIGN(4);
    _edata = .;
  } > SRAM AT > FLASH

  .bss (NOLOAD) :
  {
    _sbss = .;
    *(.bss*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > SRAM

  ASSERT(_ebss <= _sstack, "static data overlaps the stack")
}
