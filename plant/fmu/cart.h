/* The cart's motion over a Co-Simulation step, from whatever the master connects.
 *
 * The contract (README, "The plant FMU's inputs"): f is the input; the beam responds
 * to the motion of the cart. f_dot and f_ddot, where the master sets them, are taken
 * as f's derivatives (they fill the step between communication points exactly);
 * where it does not, the FMU forms them from f's input derivatives or, failing
 * those, from the last four samples of f (a cubic through them). A master that
 * sets f and f_dot or f_ddot that disagree (units, another trajectory, a frozen
 * f) is refused at the step where the disagreement is clear: the integral of
 * |sampled - given| exceeds half that of their magnitudes (from the second step
 * on: some masters start every connection at 0 for the first step). */
#ifndef PLANT_CART_H
#define PLANT_CART_H

#include "fmu_model.h"

#define CART_TERMS 6  /* f, f', ..., f^(5) at the step start */

/* Forget the samples (model_initialize). */
void cart_reset(ModelData *m);
/* The Taylor coefficients of the cart at the step start, or false (with msg) for contradicting inputs. */
bool cart_step_start(ModelData *m, double c[CART_TERMS], char *msg);
/* Leave the inputs at their extrapolation to the step end (outputs read before the master sets new
 * inputs belong to the step end). */
void cart_step_end(ModelData *m, const double c[CART_TERMS], double step);
/* f^(from)(t0 + tau) of the Taylor polynomial. */
double cart_at(const double c[CART_TERMS], int from, double tau);

#endif
