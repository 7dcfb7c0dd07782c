#ifndef FIRMWARE_H
#define FIRMWARE_H

/* Runs the control loop until board_should_stop; returns the OR of all status bits seen. */
unsigned int firmware_run(void);

#endif /* FIRMWARE_H */
