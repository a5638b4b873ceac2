/* Controller.fmu: the controller file's law (controller_law.h) behind the generic FMI glue
 * (../fmi_instance.h), which knows a model only through this header.
 *
 * The variables come from controller_variables.h, generated per controller file by
 * design/export.py: CTL_REALS(REAL) lists the inputs (the read body states, by the plant's
 * output names), the outputs (frequency and the commanded inputs, by the plant's input names)
 * and the parameters (sample_time, delay, sampling_phase, then reference, trim, limits and the
 * law's matrices, flattened row-major as A[i,j]), in the order model.c reads them.  The
 * dimensions CTL_N_* are the file's, each at most controller_law.h's CTL_MAX_*.
 * Co-Simulation only: no continuous states. */
#ifndef INSECT_MODEL_H
#define INSECT_MODEL_H

#include <stddef.h>
#include "names.h"
#include "controller_variables.h"
#include "controller_law.h"

INSECT_BEGIN_INTERNAL

#define FMU_REALS CTL_REALS   /* the glue's name of the table */
#define AS_ENUM(id, ...) VR_##id,
/* VR_der_x: where the glue's derivative value references would begin (this model has none) */
enum { CTL_REALS(AS_ENUM) VR_der_x, N_REALS = VR_der_x };
#define FIRST_INTEGER_VR 1000
#define FIRST_BOOLEAN_VR 2000
#define N_INTEGERS 0
#define N_BOOLEANS 0
#define N_STATES 0

extern const unsigned STATE_VR[1];

typedef struct {
    double real[N_REALS];
    int integer[1];
    int boolean[1];
    double time;
    ControllerLaw law;        /* from the parameters, by model_prepare */
    ControllerClock clock;    /* the committed schedule: samples taken, commands pending */
} ModelData;

typedef struct {
    char text[512];
} ModelMessage;

#define MODEL_SET_HINT(vr) ""
#define MODEL_HAS_MODEL_EXCHANGE 0   /* fmi2Instantiate and fmi3InstantiateModelExchange refuse it */
#define MODEL_TIME_VR ((unsigned)N_REALS)   /* FMI 3's independent time: after the Reals */

void model_set_start_values(ModelData *d);
const char *model_real_name(unsigned vr);
int model_check_snapshot(const ModelData *d, ModelMessage *msg);
int model_check_prepared(const ModelData *d, ModelMessage *msg);
int model_check_states(const double *xs, ModelMessage *msg);
int model_check_real(unsigned vr, double value, ModelMessage *msg);
int model_check_integer(unsigned vr, int value, ModelMessage *msg);
int model_prepare(ModelData *d, ModelMessage *msg);
void model_initialize_states(ModelData *d);
void model_get_states(const ModelData *d, double *xs);
void model_nominals(const ModelData *d, double *nominal);
void model_set_states(ModelData *d, const double *xs);
void model_update(ModelData *d);
int model_check_outputs(const ModelData *d, ModelMessage *msg);
int model_step(ModelData *d, double h, ModelMessage *msg);

INSECT_END_INTERNAL
#endif
