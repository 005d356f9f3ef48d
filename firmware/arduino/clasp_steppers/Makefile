# The sketch for the Arduino Mega 2560 with Debian's arduino-mk (make; the .hex and .elf land
# in build-mega-atmega2560/). gcc-avr 5.4's float.h lacks DECIMAL_DIG, hence the define.
BOARD_TAG    = mega
BOARD_SUB    = atmega2560
ARDUINO_LIBS = Wire
CPPFLAGS    += -DDECIMAL_DIG=__DECIMAL_DIG__
include /usr/share/arduino/Arduino.mk
