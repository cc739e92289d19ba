/* decimal_tables.h -- exact powers of ten and five, shared by the exact
 * number reader (json_check.c) and the shortest round-trip printer
 * (intensities.c). Private to src/; every entry is exactly representable. */
#ifndef PHONGD_DECIMAL_TABLES_H
#define PHONGD_DECIMAL_TABLES_H

#include <stdint.h>

__extension__ typedef unsigned __int128 u128; /* gcc and clang on 64-bit targets */

/* 10^k as a double, exact for k <= 22 (10^22 < 2^53 * 2^22). */
__attribute__((unused)) static const double pow10_exact[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* 10^k for k <= 19, the largest that fits 64 bits. */
__attribute__((unused)) static const uint64_t pow10_u64[20] = {
    1ull,
    10ull,
    100ull,
    1000ull,
    10000ull,
    100000ull,
    1000000ull,
    10000000ull,
    100000000ull,
    1000000000ull,
    10000000000ull,
    100000000000ull,
    1000000000000ull,
    10000000000000ull,
    100000000000000ull,
    1000000000000000ull,
    10000000000000000ull,
    100000000000000000ull,
    1000000000000000000ull,
    10000000000000000000ull};

/* 5^k for k <= 27, the largest that fits 64 bits. */
__attribute__((unused)) static const uint64_t pow5_u64[28] = {
    1ull,
    5ull,
    25ull,
    125ull,
    625ull,
    3125ull,
    15625ull,
    78125ull,
    390625ull,
    1953125ull,
    9765625ull,
    48828125ull,
    244140625ull,
    1220703125ull,
    6103515625ull,
    30517578125ull,
    152587890625ull,
    762939453125ull,
    3814697265625ull,
    19073486328125ull,
    95367431640625ull,
    476837158203125ull,
    2384185791015625ull,
    11920928955078125ull,
    59604644775390625ull,
    298023223876953125ull,
    1490116119384765625ull,
    7450580596923828125ull};

#endif
