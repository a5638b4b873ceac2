/* A plain C master for Controller.fmu's binary (FMI 2.0, or FMI 3.0 with -DFMI3), loaded at
 * run time (dlopen, or LoadLibrary under Windows/Wine), for tests/test_controller_builds.py.
 *
 *   controller_driver LIBRARY TOKEN N_INPUTS N_OUTPUTS VR_DELAY SAMPLE_TIME
 *
 * Inputs are value references 0 .. N_INPUTS-1, outputs the next N_OUTPUTS (design/export.py).
 * One life of an instance: 64 steps (T/8, then T/3) with deterministic inputs, the outputs
 * printed before each step; an FMU state taken, serialized, deserialized, a damaged copy
 * refused, the state restored at the end (its outputs printed once more); a second state left
 * to FreeInstance; after a reset a NaN delay refused; reset again, freed.  Exit status 0, or
 * the number of the check that failed. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#define LOAD(path) LoadLibraryA(path)
#define SYMBOL(lib, name) GetProcAddress(lib, name)
#define CLOSE(lib) FreeLibrary(lib)
typedef HMODULE Library;
#else
#include <dlfcn.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#define CLOSE(lib) dlclose(lib)
typedef void *Library;
#endif

#define MAX_VARS 64
#define GET(T, name) T *name = (T *)(void *)SYMBOL(lib, #name); if (!name) return 2

static int errors_logged = 0;

#ifdef FMI3
#include "fmi3/fmi3FunctionTypes.h"
typedef fmi3Instance Component;
typedef fmi3FMUState State;
typedef fmi3Status FmiStatus;
#define OK fmi3OK
#define ERROR fmi3Error
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)category; (void)message;
    if (status == fmi3Error) errors_logged++;
}
#else
#include "fmi2/fmi2FunctionTypes.h"
typedef fmi2Component Component;
typedef fmi2FMUstate State;
typedef fmi2Status FmiStatus;
#define OK fmi2OK
#define ERROR fmi2Error
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)category; (void)message;
    if (status == fmi2Error) errors_logged++;
}
#endif

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: controller_driver LIBRARY TOKEN N_INPUTS N_OUTPUTS VR_DELAY SAMPLE_TIME\n");
        return 1;
    }
    const char *token = argv[2];
    const int n_in = atoi(argv[3]), n_out = atoi(argv[4]);
    const unsigned vr_delay = (unsigned)atoi(argv[5]);
    const double T = atof(argv[6]);
    if (n_in < 1 || n_out < 1 || n_in + n_out > MAX_VARS || !(T > 0)) return 1;
    Library lib = LOAD(argv[1]);
    if (!lib) return 1;
    unsigned vin[MAX_VARS], vout[MAX_VARS];
    for (int i = 0; i < n_in; i++) vin[i] = (unsigned)i;
    for (int i = 0; i < n_out; i++) vout[i] = (unsigned)(n_in + i);
    double y[MAX_VARS], u[MAX_VARS];
#ifdef FMI3
    GET(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation);
    GET(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode);
    GET(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode);
    GET(fmi3SetFloat64TYPE, fmi3SetFloat64);
    GET(fmi3GetFloat64TYPE, fmi3GetFloat64);
    GET(fmi3DoStepTYPE, fmi3DoStep);
    GET(fmi3GetFMUStateTYPE, fmi3GetFMUState);
    GET(fmi3SetFMUStateTYPE, fmi3SetFMUState);
    GET(fmi3FreeFMUStateTYPE, fmi3FreeFMUState);
    GET(fmi3SerializedFMUStateSizeTYPE, fmi3SerializedFMUStateSize);
    GET(fmi3SerializeFMUStateTYPE, fmi3SerializeFMUState);
    GET(fmi3DeserializeFMUStateTYPE, fmi3DeserializeFMUState);
    GET(fmi3ResetTYPE, fmi3Reset);
    GET(fmi3TerminateTYPE, fmi3Terminate);
    GET(fmi3FreeInstanceTYPE, fmi3FreeInstance);
    Component c = fmi3InstantiateCoSimulation("driver", token, "", fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                                              NULL, logger, NULL);
#define ENTER_INIT(c) fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0)
#define EXIT_INIT(c) fmi3ExitInitializationMode(c)
#define SET(c, vr, n, v) fmi3SetFloat64(c, vr, n, v, n)
#define GET_REALS(c, vr, n, v) fmi3GetFloat64(c, vr, n, v, n)
#define STEP(c, t, h) fmi3DoStep(c, t, h, fmi3True, &event, &stop, &early, &last)
#define GET_STATE(c, s) fmi3GetFMUState(c, s)
#define SET_STATE(c, s) fmi3SetFMUState(c, s)
#define FREE_STATE(c, s) fmi3FreeFMUState(c, s)
#define STATE_SIZE(c, s, n) fmi3SerializedFMUStateSize(c, s, n)
#define SERIALIZE(c, s, b, n) fmi3SerializeFMUState(c, s, b, n)
#define DESERIALIZE(c, b, n, s) fmi3DeserializeFMUState(c, b, n, s)
#define RESET(c) fmi3Reset(c)
#define TERMINATE(c) fmi3Terminate(c)
#define FREE(c) fmi3FreeInstance(c)
    fmi3Boolean event, stop, early;
    fmi3Float64 last;
    typedef fmi3Byte Byte;
#else
    GET(fmi2InstantiateTYPE, fmi2Instantiate);
    GET(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
    GET(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode);
    GET(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
    GET(fmi2SetRealTYPE, fmi2SetReal);
    GET(fmi2GetRealTYPE, fmi2GetReal);
    GET(fmi2DoStepTYPE, fmi2DoStep);
    GET(fmi2GetFMUstateTYPE, fmi2GetFMUstate);
    GET(fmi2SetFMUstateTYPE, fmi2SetFMUstate);
    GET(fmi2FreeFMUstateTYPE, fmi2FreeFMUstate);
    GET(fmi2SerializedFMUstateSizeTYPE, fmi2SerializedFMUstateSize);
    GET(fmi2SerializeFMUstateTYPE, fmi2SerializeFMUstate);
    GET(fmi2DeSerializeFMUstateTYPE, fmi2DeSerializeFMUstate);
    GET(fmi2ResetTYPE, fmi2Reset);
    GET(fmi2TerminateTYPE, fmi2Terminate);
    GET(fmi2FreeInstanceTYPE, fmi2FreeInstance);
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    Component c = fmi2Instantiate("driver", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2False);
#define ENTER_INIT(c) (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || fmi2EnterInitializationMode(c))
#define EXIT_INIT(c) fmi2ExitInitializationMode(c)
#define SET(c, vr, n, v) fmi2SetReal(c, vr, n, v)
#define GET_REALS(c, vr, n, v) fmi2GetReal(c, vr, n, v)
#define STEP(c, t, h) fmi2DoStep(c, t, h, fmi2True)
#define GET_STATE(c, s) fmi2GetFMUstate(c, s)
#define SET_STATE(c, s) fmi2SetFMUstate(c, s)
#define FREE_STATE(c, s) fmi2FreeFMUstate(c, s)
#define STATE_SIZE(c, s, n) fmi2SerializedFMUstateSize(c, s, n)
#define SERIALIZE(c, s, b, n) fmi2SerializeFMUstate(c, s, b, n)
#define DESERIALIZE(c, b, n, s) fmi2DeSerializeFMUstate(c, b, n, s)
#define RESET(c) fmi2Reset(c)
#define TERMINATE(c) fmi2Terminate(c)
#define FREE(c) fmi2FreeInstance(c)
    typedef fmi2Byte Byte;
#endif
    if (!c) return 3;
    if (ENTER_INIT(c) || EXIT_INIT(c)) return 4;
    State kept = NULL, left = NULL, restored = NULL;
    Byte *buffer = NULL;
    size_t size = 0;
    double t = 0.0;
    for (int k = 0; k < 64; k++) {
        for (int i = 0; i < n_in; i++) y[i] = 0.05 * sin(0.37 * (double)(k * n_in + i) + (double)i);
        if (SET(c, vin, (size_t)n_in, y) || GET_REALS(c, vout, (size_t)n_out, u)) return 5;
        for (int i = 0; i < n_out; i++) printf("%.17g%c", u[i], i + 1 < n_out ? ' ' : '\n');
        if (k == 30) {
            if (GET_STATE(c, &kept) || GET_STATE(c, &left) || STATE_SIZE(c, kept, &size)) return 6;
            buffer = (Byte *)malloc(size);
            if (!buffer || SERIALIZE(c, kept, buffer, size) || DESERIALIZE(c, buffer, size, &restored)) return 7;
        }
        const double h = k < 40 ? T / 8 : T / 3;
        if (STEP(c, t, h)) return 8;
        t += h;
    }
    /* a damaged copy is refused (the glue's checksum), and changes nothing */
    buffer[size / 2] ^= 1;
    State damaged = NULL;
    if (DESERIALIZE(c, buffer, size, &damaged) != ERROR || damaged) return 9;
    free(buffer);
    if (RESET(c) || ENTER_INIT(c) || EXIT_INIT(c)) return 10;
    /* back to sample 30: the same outputs as printed there (the same inputs are still set) */
    if (SET_STATE(c, restored) || GET_REALS(c, vout, (size_t)n_out, u)) return 11;
    for (int i = 0; i < n_out; i++) printf("%.17g%c", u[i], i + 1 < n_out ? ' ' : '\n');
    if (FREE_STATE(c, &restored) || FREE_STATE(c, &kept)) return 12;
    (void)left;   /* left to FreeInstance */
    if (TERMINATE(c) || RESET(c) || ENTER_INIT(c)) return 13;
    const double nan = NAN;
    if (SET(c, &vr_delay, 1, &nan) != ERROR) return 14;
    if (RESET(c)) return 15;
    FREE(c);
    CLOSE(lib);
    if (errors_logged != 2) return 16;   /* the damaged state and the NaN, each logged once */
    return 0;
}
