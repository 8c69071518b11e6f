"""The robot's wiring as the harness sees it (devices/firmware/src/board.h),
and the motor outputs decoded from the pins' drivers.

simavr 1.6 does not route timer 1's compare outputs to the port pins, so the
harness reads an output pin the way the chip's pin multiplexer decides it:
while the timer's COM bits claim the pin it carries the PWM (high for
(OCR + 1) / (TOP + 1) of each period), otherwise it is the PORT bit.
"""

from __future__ import annotations

from devices.robots.fil.harness import Harness

SENSOR_PORTS = "ACDF"  # sensors 0-7, 8-15, 16-23, 24-31
CONTROL_PORT = "G"
MARKER_LEFT_BIT, MARKER_RIGHT_BIT, BUTTON_BIT = 0, 1, 2
DIR_LEFT_BIT, DIR_RIGHT_BIT = 3, 4
SAMPLE_PORT, SAMPLE_BIT = "B", 7
PWM_LEFT_BIT, PWM_RIGHT_BIT = 5, 6

# data-space addresses of the ATmega64/128 registers read here
PORTB, DDRB, PORTG = 0x38, 0x37, 0x65
TCCR1A, OCR1A, OCR1B, ICR1 = 0x4F, 0x4A, 0x48, 0x46
COM1A_SHIFT, COM1B_SHIFT = 6, 4


def drive_sensors(h: Harness, sensors: int, markers: int, button_pressed: bool) -> None:
    """Put one reading of the world on the input pins."""
    for k, port in enumerate(SENSOR_PORTS):
        h.set_port(port, (sensors >> (8 * k)) & 0xFF)
    h.set_pin(CONTROL_PORT, MARKER_LEFT_BIT, bool(markers & 1))
    h.set_pin(CONTROL_PORT, MARKER_RIGHT_BIT, bool(markers & 2))
    press_button(h, button_pressed)


def press_button(h: Harness, pressed: bool) -> None:
    h.set_pin(CONTROL_PORT, BUTTON_BIT, not pressed)  # the button pulls the pin to ground


def _output(h: Harness, com_shift: int, ocr: int, pin_bit: int) -> float:
    """Fraction of each PWM period that an output pin is high."""
    com = (h.peek(TCCR1A) >> com_shift) & 3
    if com & 2:  # the timer drives the pin
        # fast PWM (mode 14): high from BOTTOM through the compare match,
        # OCR + 1 counts of TOP + 1; OCR >= TOP is high throughout
        top = h.peek16(ICR1)
        high = (min(h.peek16(ocr), top) + 1) / (top + 1)
        return 1.0 - high if com == 3 else high
    driven = h.peek(DDRB) >> pin_bit & 1
    return float(driven and h.peek(PORTB) >> pin_bit & 1)


def motor_duties(h: Harness) -> tuple[float, float]:
    """Signed duty of each motor: the PWM fraction, negative with the
    direction pin high."""
    direction = h.peek(PORTG)
    left = _output(h, COM1A_SHIFT, OCR1A, PWM_LEFT_BIT)
    right = _output(h, COM1B_SHIFT, OCR1B, PWM_RIGHT_BIT)
    if direction >> DIR_LEFT_BIT & 1:
        left = -left
    if direction >> DIR_RIGHT_BIT & 1:
        right = -right
    return left, right
