/* The hook interface between the cosim FMU framework and one plant model.
 *
 * A plant is one folder fmus/<Name>/ with
 *   model.yaml  the single definition of its variables (name, value reference, causality,
 *               variability, start, unit, bounds, dependencies); the build generates
 *               modelDescription.xml (FMI 2.0 and 3.0) and variables.h / variables.c from it;
 *   model.c     the equations: the hooks below, and nothing else.
 *
 * variables.h (generated) defines the struct ModelVariables with one field per variable (named
 * like the variable, "der(v)" becomes der_v), the value references VR_<field>, and the capability
 * macros MODEL_NX (number of continuous states), MODEL_NZ (number of event indicators: Real variables
 * listed in model.yaml's event_indicators, whose values the framework reads after model_outputs),
 * MODEL_HAS_STEP_UPDATE, MODEL_HAS_EVENT_UPDATE, MODEL_HAS_VALIDATE and MODEL_HAS_CHECK.
 * Start values and parameter defaults are set by the generated model_set_start_values(); bounds
 * declared in model.yaml (min, max, greater_than) are checked by the framework.
 *
 * The framework owns everything else: the FMI 2.0 / 3.0 call sequence, logging, value access,
 * FMU state get/set/serialisation, reset, the integrator used by doStep (fixed-step RK4 or adaptive
 * Dormand-Prince 5(4)) with event location, Model Exchange.
 * Hooks never log, allocate or jump: they compute.
 */
#ifndef MODEL_H
#define MODEL_H

#include <stddef.h>
#include "variables.h"

/* Required. Compute the continuous and discrete states (and any other calculated start values)
 * from the parameters, e.g. m->v = m->v0. Called during initialization (possibly several times,
 * it must be idempotent) and never afterwards. */
void model_initialize(ModelVariables *m);

/* Required. Compute the outputs and other calculated variables from the inputs, parameters and
 * states at time `time`. For continuous models the derivatives (der_*) are up to date when it
 * is called. */
void model_outputs(ModelVariables *m, double time);

#if MODEL_NX > 0
/* Required for continuous models. Compute every der_* field from the inputs, parameters and
 * states at time `time`. Must not change anything else: the integrator calls it at trial states. */
void model_derivatives(ModelVariables *m, double time);
#endif

#if MODEL_HAS_STEP_UPDATE
/* Required for discrete (Co-Simulation only) models. Advance the discrete states over one
 * communication step [time, time + h] with the inputs held at their current values. */
void model_step(ModelVariables *m, double time, double h);
#endif

#if MODEL_HAS_EVENT_UPDATE
/* Optional (model.yaml: event_update_hook: true). Called at every event: after initialization (the
 * initial event), at a time event (time reached event->next_time of the previous call), at a state
 * event (an event indicator changed sign; the states are those at the crossing) and, in Model
 * Exchange, whenever the importer enters Event Mode. Update discrete states, re-initialise
 * continuous states (then set event->states_changed), schedule the next time event
 * (event->next_time_defined, event->next_time) or ask to end the simulation (event->terminate).
 * The framework clears *event before the call and calls it once per event (the event iteration of
 * Model Exchange ends after one update: newDiscreteStatesNeeded is always false). */
void model_event_update(ModelVariables *m, double time, EventInfo *event);
#endif

#if MODEL_HAS_FAULTS
/* Test FMUs only (model.yaml: fault_hook: true): the number of values to write past the end of a
 * get request that includes value reference vr, to test that importers guard their buffers. */
size_t model_fault_overrun(const ModelVariables *m, unsigned int vr);
#endif

#if MODEL_HAS_VALIDATE
/* Optional (model.yaml: validate_hook: true). Checks that bounds in model.yaml cannot express.
 * Return 0 if the parameters are valid, otherwise write a one-line message naming the parameter
 * and its value into message[size] and return nonzero. */
int model_validate(const ModelVariables *m, char *message, size_t size);
#endif

#if MODEL_HAS_CHECK
/* Optional (model.yaml: check_hook: true). Called at the end of every Co-Simulation doStep with
 * the states at the new time: return 0 if the model is still valid, otherwise write a one-line
 * message (what is wrong, with values) into message[size] and return nonzero; doStep then
 * returns Error with that message. For conditions the equations cannot continue from.
 * MODEL_CHECK_WARNING instead logs the message as a warning (logStatusWarning) and doStep
 * returns OK: something the importer should know but the model can continue from. */
#define MODEL_CHECK_WARNING 2
int model_check(const ModelVariables *m, double time, char *message, size_t size);
#endif

#if MODEL_HAS_RELEASE
/* Optional (model.yaml: release_hook: true). Called when the instance is freed: release what
 * model_initialize took for it outside the model variables (e.g. a solver workspace that exists
 * once per process). */
void model_release(ModelVariables *m);
#endif

#endif /* MODEL_H */
