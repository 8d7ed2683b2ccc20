/* Minimal math.h for freestanding stand-in targets (clang --target=msp430): only the
 * declarations the generated code uses; nothing is linked, the build only compiles. */
#ifndef STAND_IN_MATH_H
#define STAND_IN_MATH_H
float sinf(float); float cosf(float); float tanf(float); float sqrtf(float);
float fabsf(float); float atan2f(float, float); float atanf(float); float expf(float);
float logf(float); float tanhf(float); float fminf(float, float); float fmaxf(float, float);
double sin(double); double cos(double); double tan(double); double sqrt(double);
double fabs(double); double atan2(double, double); double atan(double); double exp(double);
double log(double); double tanh(double); double fmin(double, double); double fmax(double, double);
#endif
