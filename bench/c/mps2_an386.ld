/* Memory map of QEMU's mps2-an386 (AN386: Cortex-M4 + FPU) for the emulated replay (mps2_an386.c).
 * QEMU hw/arm/mps2.c: 4 MiB ZBT SSRAM1 at 0 (where -kernel loads the image and the core fetches its
 * vector table), 4 MiB ZBT SSRAM2/3 at 0x20000000. Both are RAM in QEMU; the code region is used as flash. */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)
_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > CODE
    .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    _sidata = LOADADDR(.data);
    .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > CODE
    .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
}
