/**
 * @file balancer_harness.c
 * @brief Drives the generated Balancer once per pitch law over random readings and
 * commands, and reports a hash of every torque; `codegen/tests/c_common/mod.rs` computes
 * the same stream and runs the Rust `Balancer` on it.
 *
 * Per law `k`: the generator seeded with `balancer_seed(k)`, `BALANCER_VECTORS` samples,
 * each of seven words (gyro, accelerometer x and z codes in the filter's declared ranges,
 * the two encoder counters, a command word and its argument over the whole `int16_t`
 * range). One vector in 64 (the command word's low six bits zero) gives a command before
 * its step, its kind chosen by the next bits. The report: `B <law> <vectors> <hash>` per
 * law, and with HARNESS_PRINT_WORDS `V <left> <right>` per vector before it.
 */
#include "balancer_harness.h"
#include "report_text.h"

/** The full range of an `int16_t` word. */
static const word_range full_word = { -32768, 32767, -32768, 32767 };

/** The command of a vector, if it gives one (the PIL's `command_of`). */
static bool command_of(int32_t word, int32_t argument, ROBOT_COMMAND *command)
{
    const uint32_t w = (uint32_t)word & 0xFFFFu;
    if ((w & 0x3Fu) != 0u) {
        return false;
    }
    command->lean = 0;
    command->rate = 0;
    command->x = 0;
    switch ((w >> 6) % 6u) {
    case 0u: command->operation = ROBOT_OPERATION(BALANCE); break;
    case 1u: command->operation = ROBOT_OPERATION(FORWARD); command->lean = (int16_t)argument; break;
    case 2u: command->operation = ROBOT_OPERATION(BACKWARD); command->lean = (int16_t)argument; break;
    case 3u: command->operation = ROBOT_OPERATION(TURN_LEFT); command->rate = (int16_t)argument; break;
    case 4u: command->operation = ROBOT_OPERATION(TURN_RIGHT); command->rate = (int16_t)argument; break;
    default: command->operation = ROBOT_OPERATION(GO_TO); command->x = ROBOT_POSITION(argument); break;
    }
    return true;
}

/* The balancer's state, outside main's stack (small targets). */
static ROBOT_BALANCER balancer;

void balancer_harness_run(void)
{
    uint16_t law;
    for (law = 0u; law < (uint16_t)ROBOT_LAW_COUNT; law++) {
        vector_rng rng = vector_rng_new(balancer_seed(law));
        uint32_t hash = VECTOR_HASH_START;
        uint32_t v;
        ROBOT_INIT_LAW(&balancer, (ROBOT_LAW)law);
        for (v = 0u; v < (uint32_t)BALANCER_VECTORS; v++) {
            ROBOT_READINGS readings;
            ROBOT_TORQUES torques;
            ROBOT_COMMAND command;
            int32_t word;
            int32_t argument;
            readings.gyro = (uint16_t)vector_word(&rng, &balancer_reading_ranges[0]);
            readings.accel_x = (uint16_t)vector_word(&rng, &balancer_reading_ranges[1]);
            readings.accel_z = (uint16_t)vector_word(&rng, &balancer_reading_ranges[2]);
            readings.encoder_left = ROBOT_COUNTER(vector_word(&rng, &full_word));
            readings.encoder_right = ROBOT_COUNTER(vector_word(&rng, &full_word));
            word = vector_word(&rng, &full_word);
            argument = vector_word(&rng, &full_word);
            if (command_of(word, argument, &command)) {
                ROBOT_SET_COMMAND(&balancer, &command);
            }
            ROBOT_STEP(&balancer, &readings, &torques);
            hash = vector_hash(hash, (int32_t)torques.left);
            hash = vector_hash(hash, (int32_t)torques.right);
#if defined(HARNESS_PRINT_WORDS)
            put_text("V ");
            put_decimal((int32_t)torques.left);
            harness_put(' ');
            put_decimal((int32_t)torques.right);
            harness_put('\n');
#endif
        }
        put_text("B ");
        put_decimal((int32_t)law);
        harness_put(' ');
        put_decimal((int32_t)BALANCER_VECTORS);
        harness_put(' ');
        put_decimal((int32_t)hash);
        harness_put('\n');
    }
    put_text("END\n");
}
