/* The drop-in form in C (`../drive.toml`, with [sensors] and [pwm]): the PWM interrupt hands
 * the controller its ADC and encoder readings and writes back the three compare values. No
 * conversion is written by hand: offsets, gains, Clarke and Park, angle and speed from the
 * encoder, modulation and timer scaling are in the generated step, in fixed point. The
 * registers are stand-ins for a vendor header (STM32-style names).
 *
 *   pmsmc compile examples/pm270l8/drive.toml --target c --out gen
 *   cc -std=c99 -Wall -Wextra -Werror -I gen -c pwm_isr.c
 */
#include <stdint.h>
#include "pm270drive.h"

extern volatile uint32_t ADC1_DR, ADC2_DR, ADC3_DR, TIM2_CNT, TIM1_CCR1, TIM1_CCR2, TIM1_CCR3;
extern volatile float torque_cmd_nm; /* from the speed loop or the bus */
volatile uint32_t sensor_faults;

static pm270drive_state_t state; /* pm270drive_reset(&state) at start-up */

void TIM1_UP_IRQHandler(void) /* 20 kHz, at the counter's valley */
{
    pm270drive_inputs_t in;
    pm270drive_outputs_t out;
    in.ia_counts = pm270drive_in_ia_counts_from_raw(ADC1_DR);
    in.ib_counts = pm270drive_in_ib_counts_from_raw(ADC2_DR);
    in.vdc_counts = pm270drive_in_vdc_counts_from_raw(ADC3_DR);
    in.encoder_count = pm270drive_in_encoder_count_from_raw(TIM2_CNT);
    in.torque_ref = pm270drive_in_torque_ref_from_si(torque_cmd_nm);
    pm270drive_step(&state, &in, &out);
    TIM1_CCR1 = (uint32_t)out.cmp_a;
    TIM1_CCR2 = (uint32_t)out.cmp_b;
    TIM1_CCR3 = (uint32_t)out.cmp_c;
    if (out.status != 0) {
        sensor_faults++; /* a reading was out of range: saturated, never wrapped */
    }
}

void controller_init(void)
{
    pm270drive_reset(&state);
}
