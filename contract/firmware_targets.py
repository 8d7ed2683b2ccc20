"""Where the firmware runs in ``hil-run pil``: one record per target (docs/target.md).

The generator renders a target's compiler flags and clock into the package's firmware
Makefile and HAL; the runner offers the targets as ``--target`` choices, builds an
image with the record's Makefile target and starts its emulator. A new target is a row
here, its HAL template and linker script, and its Makefile rule.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FirmwareTarget:
    name: str  # the --target word
    doc: str  # what --help says of it
    make_target: str  # the package's firmware/Makefile target that builds it
    hal: str  # its HAL, firmware/<hal> in the package
    linker_script: str | None = None  # firmware/<linker_script>, for a bare-metal image
    image: str | None = None  # the image the make target writes, under its OUT folder
    cflags: tuple[str, ...] = ()  # the Makefile's flags for it (rendered from here)
    emulator: str | None = None  # the program that runs the image (None: it runs itself)
    machine: str | None = None  # the emulator's board (-M)
    core_hz: int | None = None  # the board's core clock: SysTick's, so the step timer's
    # the clock of the part an emulated board stands for: shares of Ts are estimated at it
    part_hz: int | None = None
    emulator_defs: tuple[str, ...] = ()  # -D flags an image for the emulator is built with
    # whether hil_runner/link/cycles.py's Cortex-M4 / STM32F405 cycle model prices it
    cycle_model: bool = False
    # the rate of the fine timer the emulated image counts in (None: core_hz)
    emulated_tick_hz: int | None = None

    @property
    def tick_hz(self) -> int | None:
        """What one tick of the emulated image's step timer is: its rate in Hz."""
        return self.emulated_tick_hz or self.core_hz
    debian: tuple[str, ...] = ()  # the Debian packages its tools come in


def cortex_m_flags(cpu: str, fpu: str) -> tuple[str, ...]:
    """A bare-metal Cortex-M build's flags: hardware single precision and no fused
    multiply-adds (the same float bits as the host's float build), every warning an
    error, no function's frame over 2 KiB."""
    return ("-std=c99", "-O2", f"-mcpu={cpu}", "-mthumb", f"-mfpu={fpu}",
            "-mfloat-abi=hard", "-ffp-contract=off", "-ffunction-sections",
            "-fdata-sections", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
            "-Wdouble-promotion", "-Wstack-usage=2048", "-Werror")


QEMU_TIM2_HZ = 1_000_000_000  # QEMU 7.2's STM32 TIM2 counts virtual nanoseconds

HOST = FirmwareTarget(
    "host", "the firmware built for this machine, on a pseudo-terminal", "host",
    "hal_posix.c")
CORTEX_M4_QEMU = FirmwareTarget(
    "cortex-m4-qemu",
    "cross-compiled for an Arm Cortex-M4F (arm-none-eabi-gcc) and run on an emulated board "
    "(qemu-system-arm -M mps2-an386), instructions per step measured (docs/target.md)",
    "cortex-m4", "hal_cortex_m.c", linker_script="cortex_m4.ld",
    image="cortex-m4/firmware.elf",
    cflags=cortex_m_flags("cortex-m4", "fpv4-sp-d16"),
    emulator="qemu-system-arm", machine="mps2-an386", core_hz=25_000_000,
    part_hz=168_000_000,  # an STM32F405's
    cycle_model=True,
    debian=("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm"))

CORTEX_M7_QEMU = FirmwareTarget(
    "cortex-m7-qemu",
    "the same firmware cross-compiled for an Arm Cortex-M7 (FPv5, double-precision unit "
    "unused) and run on QEMU's mps2-an500, which has the AN386's UART, timer and memory map",
    "cortex-m7", "hal_cortex_m.c", linker_script="cortex_m4.ld",
    image="cortex-m7/firmware.elf",
    cflags=cortex_m_flags("cortex-m7", "fpv5-d16"),
    emulator="qemu-system-arm", machine="mps2-an500", core_hz=25_000_000,
    part_hz=216_000_000,  # an STM32F7's
    debian=("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm"))

STM32F405_QEMU = FirmwareTarget(
    "stm32f405-qemu",
    "an STM32F405 (Cortex-M4F, 168 MHz): its own HAL (clock tree, USART1, TIM2, IWDG) run "
    "on QEMU's netduinoplus2 (docs/target.md: flashing a board)",
    "stm32f405", "hal_stm32f405.c", linker_script="stm32f405.ld",
    image="stm32f405/firmware.elf", cflags=CORTEX_M4_QEMU.cflags,
    emulator="qemu-system-arm", machine="netduinoplus2", core_hz=168_000_000,
    part_hz=168_000_000, cycle_model=True,
    # QEMU (7.2) models no RCC (its clock is 168 MHz from reset), its TIM2 counts
    # virtual nanoseconds (measured: a step's count equals the M4F image's instructions),
    # and its USART raises no TXE interrupt: the emulated image transmits by polling
    emulator_defs=("-DFW_CLOCK_SETUP=0", f"-DFW_TIMER_HZ={QEMU_TIM2_HZ}u", "-DFW_TX_POLLED=1"),
    emulated_tick_hz=QEMU_TIM2_HZ,
    debian=("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm"))

FIRMWARE_TARGETS = {t.name: t for t in (HOST, CORTEX_M4_QEMU, CORTEX_M7_QEMU, STM32F405_QEMU)}
# the bare-metal Cortex-M targets, each a Makefile rule
CORTEX_M_TARGETS = (CORTEX_M4_QEMU, CORTEX_M7_QEMU, STM32F405_QEMU)

