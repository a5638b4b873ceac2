/* The generic FMI glue (see fmi_instance.h).  No writable globals: every instance owns its
 * ModelData and its FMU states. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi_instance.h"

/* ------------------------------------------------------------------ the state-machine table */

#define FMI_FUNCTION_NAME_ENTRY(name, me, cs) #name,
#define FMI_FUNCTION_MODES_ENTRY(name, me, cs) {(unsigned char)(me), (unsigned char)(cs)},
const char *const FMI_FUNCTION_NAME[N_FMI_FUNCTIONS] = {FMI_FUNCTIONS(FMI_FUNCTION_NAME_ENTRY)};
const unsigned char FMI_ALLOWED_MODES[N_FMI_FUNCTIONS][2] = {FMI_FUNCTIONS(FMI_FUNCTION_MODES_ENTRY)};

static const char *mode_name(int mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INITIALIZATION: return "Initialization Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONTINUOUS: return "Continuous-Time Mode";
    case MODE_STEP: return "Step Mode (step complete)";
    case MODE_TERMINATED: return "Terminated";
    case MODE_ERROR: return "the error state (after an error only the getters, Reset, FreeInstance and SetFMUstate)";
    default: return "an unknown mode";
    }
}

static const char *interface_name(Interface i) { return i == INTERFACE_ME ? "Model Exchange" : "Co-Simulation"; }

/* ------------------------------------------------------------------ logging */

static unsigned category_bit(const char *category)
{
    static const char *const names[] = {"logStatusError", "logStatusWarning", "logStatusDiscard", "logCalls"};
    for (unsigned k = 0; k < 4; k++)
        if (category && strcmp(category, names[k]) == 0) return 1u << k;
    return 0;
}

static void vlog(Instance *inst, Status status, const char *category, const char *fmt, va_list ap)
{
    if (!inst || !inst->emit || !(inst->log_categories & category_bit(category))) return;
    char text[1024];
    vsnprintf(text, sizeof text, fmt, ap);
    inst->emit(inst, status, category, text);
}

void instance_log(Instance *inst, Status status, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, category, fmt, ap);
    va_end(ap);
}

Status instance_error(Instance *inst, FmiFunction fn, const char *fmt, ...)
{
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    instance_log(inst, STATUS_ERROR, "logStatusError", "%s: %s", FMI_FUNCTION_NAME[fn], text);
    inst->mode = MODE_ERROR;
    return STATUS_ERROR;
}

int instance_allowed(Instance *inst, FmiFunction fn)
{
    if (!inst) return 0;
    const unsigned char modes = FMI_ALLOWED_MODES[fn][inst->interface];
    if (!(modes & inst->mode)) {
        if (!modes)
            instance_error(inst, fn, "illegal call sequence: not a function of %s instances",
                           interface_name(inst->interface));
        else
            instance_error(inst, fn, "illegal call sequence: not allowed in %s", mode_name(inst->mode));
        return 0;
    }
    instance_log(inst, STATUS_OK, "logCalls", "%s", FMI_FUNCTION_NAME[fn]);
    return 1;
}

Status instance_set_debug_logging(Instance *inst, FmiFunction fn, int on, size_t n, const char *const categories[])
{
    if (n > 0 && !categories) return instance_error(inst, fn, "NULL categories with nCategories = %zu", n);
    unsigned bits = 0;
    for (size_t i = 0; i < n; i++) {
        const unsigned bit = category_bit(categories[i]);
        if (!bit)
            return instance_error(inst, fn, "unknown log category '%s' (known: logStatusError, logStatusWarning, "
                                            "logStatusDiscard, logCalls)", categories[i] ? categories[i] : "(null)");
        bits |= bit;
    }
    if (n == 0) inst->log_categories = on ? LOG_ALL : 0;
    else if (on) inst->log_categories = bits;  /* only the given categories */
    else inst->log_categories &= ~bits;
    return STATUS_OK;
}

/* ------------------------------------------------------------------ instances */

Instance *instance_new(const char *name, Interface interface, int fmi_version, EmitFunction emit,
                       void (*logger)(void), void *environment, int logging_on)
{
    Instance *inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->name = (char *)malloc(strlen(name) + 1);
    if (!inst->name) { free(inst); return NULL; }
    strcpy(inst->name, name);
    inst->interface = interface;
    inst->fmi_version = fmi_version;
    inst->emit = emit;
    inst->logger = logger;
    inst->environment = environment;
    inst->log_categories = logging_on ? LOG_ALL : (LOG_ERROR | LOG_WARNING | LOG_DISCARD);
    inst->mode = MODE_INSTANTIATED;
    model_set_start_values(&inst->d);
    return inst;
}

/* ------------------------------------------------------------------ FMU states */

#define SNAPSHOT_TAG 0x534E4150u /* "SNAP": marks a live Snapshot of this FMU */

struct Snapshot {
    unsigned tag;
    Interface interface;
    int mode, prepared;
    ModelData d;
    Instance *owner;
    Snapshot *prev, *next;  /* the owner's list */
};

static void unlink_snapshot(Snapshot *s)
{
    if (s->prev) s->prev->next = s->next;
    else if (s->owner) s->owner->snapshots = s->next;
    if (s->next) s->next->prev = s->prev;
    s->prev = s->next = NULL;
}

static Snapshot *new_snapshot(Instance *inst)
{
    Snapshot *s = (Snapshot *)calloc(1, sizeof *s);
    if (!s) return NULL;
    s->tag = SNAPSHOT_TAG;
    s->owner = inst;
    s->next = inst->snapshots;
    if (s->next) s->next->prev = s;
    inst->snapshots = s;
    return s;
}

void instance_free(Instance *inst)
{
    if (!inst) return;
    while (inst->snapshots) {  /* FMU states the importer did not free */
        Snapshot *s = inst->snapshots;
        unlink_snapshot(s);
        s->tag = 0;
        free(s);
    }
    free(inst->name);
    free(inst);
}

/* ------------------------------------------------------------------ modes */

/* Bring outputs and derivatives up to date; before initialization is complete this also
 * derives the calculated start values from the current parameters. */
static Status make_current(Instance *inst, FmiFunction fn)
{
    if (inst->current) return STATUS_OK;
    if (inst->mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) {
        ModelMessage m;
        if (model_prepare(&inst->d, &m)) return instance_error(inst, fn, "%s", m.text);
        model_initialize_states(&inst->d);
    } else if (!inst->prepared) {
        return instance_error(inst, fn, "no values to report: initialization failed (see the earlier error)");
    }
    model_update(&inst->d);
    ModelMessage bad;   /* every Real finite, the quaternion an attitude: never NaN with OK */
    if (model_check_outputs(&inst->d, &bad)) return instance_error(inst, fn, "%s", bad.text);
    inst->current = 1;
    return STATUS_OK;
}

Status instance_setup(Instance *inst, FmiFunction fn, double start_time)
{
    if (!isfinite(start_time)) return instance_error(inst, fn, "startTime = %g must be finite", start_time);
    inst->d.time = start_time;
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *inst, FmiFunction fn)
{
    (void)fn;
    inst->mode = MODE_INITIALIZATION;
    inst->current = 0;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *inst, FmiFunction fn)
{
    ModelMessage m;
    if (model_prepare(&inst->d, &m)) return instance_error(inst, fn, "%s", m.text);
    model_initialize_states(&inst->d);
    model_update(&inst->d);
    if (model_check_outputs(&inst->d, &m)) return instance_error(inst, fn, "%s", m.text);
    inst->current = 1;
    inst->prepared = 1;
    inst->mode = inst->interface == INTERFACE_ME ? MODE_EVENT : MODE_STEP;
    return STATUS_OK;
}

Status instance_terminate(Instance *inst, FmiFunction fn)
{
    (void)fn;
    inst->mode = MODE_TERMINATED;
    return STATUS_OK;
}

Status instance_reset(Instance *inst, FmiFunction fn)
{
    (void)fn;
    model_set_start_values(&inst->d);
    inst->mode = MODE_INSTANTIATED;
    inst->current = 0;
    inst->prepared = 0;
    return STATUS_OK;
}

/* ------------------------------------------------------------------ variables */

typedef enum { K_INPUT, K_PARAMETER, K_EXACT, K_CALCULATED } Kind;

#define KIND_OF(id, name, causality, variability, initial, ...) KIND_##causality##_##initial,
#define KIND_input_none K_INPUT
#define KIND_parameter_exact K_PARAMETER
#define KIND_calculatedParameter_calculated K_CALCULATED
#define KIND_output_exact K_EXACT
#define KIND_output_calculated K_CALCULATED
#define KIND_output_none K_CALCULATED
#define KIND_local_exact K_EXACT
#define KIND_local_calculated K_CALCULATED
static const unsigned char REAL_KIND[VR_der_x] = {FMU_REALS(KIND_OF)};

static Kind real_kind(unsigned vr) { return vr < (unsigned)VR_der_x ? (Kind)REAL_KIND[vr] : K_CALCULATED; }

static int is_state_vr(unsigned vr)
{
    for (int i = 0; i < N_STATES; i++)
        if (STATE_VR[i] == vr) return 1;
    return 0;
}

static const char *real_name(unsigned vr, char *buf, size_t size)
{
    if (vr >= (unsigned)VR_der_x && vr < (unsigned)N_REALS) {
        snprintf(buf, size, "der(%s)", model_real_name(STATE_VR[vr - VR_der_x]));
        return buf;
    }
    return model_real_name(vr);
}

#define CHECK_ARRAYS(values) \
    if (nvr > 0 && (!vr || !(values))) return instance_error(inst, fn, "NULL array with nvr = %zu", nvr)

Status instance_get_reals(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, double value[])
{
    CHECK_ARRAYS(value);
    if (nvr == 0) return STATUS_OK;
    int calculated = 0;   /* only calculated values (and states) need the model evaluated */
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= N_REALS) return instance_error(inst, fn, "unknown value reference %u", vr[i]);
        calculated |= real_kind(vr[i]) == K_CALCULATED || is_state_vr(vr[i]);
    }
    if (calculated && make_current(inst, fn) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nvr; i++) {
        const double v = inst->d.real[vr[i]];
        ModelMessage m;
        /* an infinity the model admits (Controller.fmu's "no limit") is a value like any other */
        if (!isfinite(v) && (isnan(v) || model_check_real(vr[i], v, &m))) {
            char buf[128];
            return instance_error(inst, fn, "%s = %g is not finite (the model cannot evaluate it at this state and input)",
                                  real_name(vr[i], buf, sizeof buf), v);
        }
        value[i] = v;
    }
    return STATUS_OK;
}

static int integer_index(unsigned vr) { return vr >= FIRST_INTEGER_VR && vr < FIRST_INTEGER_VR + (unsigned)N_INTEGERS ? (int)(vr - FIRST_INTEGER_VR) : -1; }
static int boolean_index(unsigned vr) { return vr >= FIRST_BOOLEAN_VR && vr < FIRST_BOOLEAN_VR + (unsigned)N_BOOLEANS ? (int)(vr - FIRST_BOOLEAN_VR) : -1; }

Status instance_get_integers(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, int value[])
{
    CHECK_ARRAYS(value);
    for (size_t i = 0; i < nvr; i++)
        if (integer_index(vr[i]) < 0) return instance_error(inst, fn, "unknown value reference %u", vr[i]);
    for (size_t i = 0; i < nvr; i++) value[i] = inst->d.integer[integer_index(vr[i])];
    return STATUS_OK;
}

Status instance_get_booleans(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, int value[])
{
    CHECK_ARRAYS(value);
    for (size_t i = 0; i < nvr; i++)
        if (boolean_index(vr[i]) < 0) return instance_error(inst, fn, "unknown value reference %u", vr[i]);
    for (size_t i = 0; i < nvr; i++) value[i] = inst->d.boolean[boolean_index(vr[i])] ? 1 : 0;
    return STATUS_OK;
}

static int before_run(const Instance *inst) { return (inst->mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) != 0; }

Status instance_set_reals(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, const double value[])
{
    CHECK_ARRAYS(value);
    for (size_t i = 0; i < nvr; i++) {  /* check all, then set all: a refused call changes nothing */
        if (vr[i] >= N_REALS) return instance_error(inst, fn, "unknown value reference %u", vr[i]);
        const Kind kind = real_kind(vr[i]);
        char buf[128];
        if (kind == K_CALCULATED)
            return instance_error(inst, fn, "%s (value reference %u) is calculated and cannot be set%s",
                                  real_name(vr[i], buf, sizeof buf), vr[i],
                                  MODEL_SET_HINT(vr[i]));
        if (kind != K_INPUT && !before_run(inst))
            return instance_error(inst, fn, "%s (value reference %u) can only be set before initialization is "
                                            "complete (a parameter or start value)", model_real_name(vr[i]), vr[i]);
        ModelMessage m;
        if (model_check_real(vr[i], value[i], &m)) return instance_error(inst, fn, "%s", m.text);
    }
    for (size_t i = 0; i < nvr; i++) {
        inst->d.real[vr[i]] = value[i];
        inst->current = 0;
        if (real_kind(vr[i]) != K_INPUT) inst->prepared = 0;
    }
    return STATUS_OK;
}

/* The checks shared by the Integer and Boolean setters (all of them parameters): every value
 * reference known and settable now, before any value is applied. */
static Status check_parameter_refs(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr,
                                   int (*index)(unsigned))
{
    for (size_t i = 0; i < nvr; i++) {
        if (index(vr[i]) < 0) return instance_error(inst, fn, "unknown value reference %u", vr[i]);
        if (!before_run(inst))
            return instance_error(inst, fn, "value reference %u is a parameter: it can only be set before "
                                            "initialization is complete", vr[i]);
    }
    return STATUS_OK;
}

Status instance_set_integers(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, const int value[])
{
    CHECK_ARRAYS(value);
    if (check_parameter_refs(inst, fn, vr, nvr, integer_index) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nvr; i++) {
        ModelMessage m;
        if (model_check_integer(vr[i], value[i], &m)) return instance_error(inst, fn, "%s", m.text);
    }
    for (size_t i = 0; i < nvr; i++) {
        const int k = integer_index(vr[i]);   /* >= 0 (checked): the test tells the compiler so */
        if (k >= 0) inst->d.integer[k] = value[i];
    }
    if (nvr > 0) inst->current = inst->prepared = 0;
    return STATUS_OK;
}

Status instance_set_booleans(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr, const int value[])
{
    CHECK_ARRAYS(value);
    if (check_parameter_refs(inst, fn, vr, nvr, boolean_index) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nvr; i++) {
        const int k = boolean_index(vr[i]);
        if (k >= 0) inst->d.boolean[k] = value[i] ? 1 : 0;
    }
    if (nvr > 0) inst->current = inst->prepared = 0;
    return STATUS_OK;
}

Status instance_no_strings(Instance *inst, FmiFunction fn, const unsigned vr[], size_t nvr)
{
    if (nvr == 0) return STATUS_OK;
    return instance_error(inst, fn, "unknown value reference %u (the model has no variables of this type)", vr ? vr[0] : 0u);
}

/* ------------------------------------------------------------------ Model Exchange */

Status instance_check_count(Instance *inst, FmiFunction fn, size_t n, size_t expected, const void *array, const char *what)
{
    if (n != expected) return instance_error(inst, fn, "%s = %zu, the model has %zu", what, n, expected);
    if (n > 0 && !array) return instance_error(inst, fn, "NULL array");
    return STATUS_OK;
}

Status instance_set_time(Instance *inst, FmiFunction fn, double time)
{
    if (!isfinite(time)) return instance_error(inst, fn, "time = %g must be finite", time);
    inst->d.time = time;
    return STATUS_OK;
}

Status instance_get_states(Instance *inst, FmiFunction fn, double x[], size_t nx)
{
    if (instance_check_count(inst, fn, nx, N_STATES, x, "nx") != STATUS_OK) return STATUS_ERROR;
    if (make_current(inst, fn) != STATUS_OK) return STATUS_ERROR;
    model_get_states(&inst->d, x);
    return STATUS_OK;
}

Status instance_set_states(Instance *inst, FmiFunction fn, const double x[], size_t nx)
{
    if (instance_check_count(inst, fn, nx, N_STATES, x, "nx") != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return instance_error(inst, fn, "the state %s = %g is not finite", model_real_name(STATE_VR[i]), x[i]);
    ModelMessage m;
    if (model_check_states(x, &m)) return instance_error(inst, fn, "%s", m.text);
    model_set_states(&inst->d, x);
    inst->current = 0;
    return STATUS_OK;
}

Status instance_get_derivatives(Instance *inst, FmiFunction fn, double dx[], size_t nx)
{
    if (instance_check_count(inst, fn, nx, N_STATES, dx, "nx") != STATUS_OK) return STATUS_ERROR;
    if (make_current(inst, fn) != STATUS_OK) return STATUS_ERROR;
    /* nx == N_STATES (checked); the constant bound: a model without states has no loop */
    for (int i = 0; i < N_STATES; i++)
        if (!isfinite(inst->d.real[VR_der_x + i]))
            return instance_error(inst, fn, "der(%s) = %g is not finite (the model cannot evaluate it at this state and input)",
                                  model_real_name(STATE_VR[i]), inst->d.real[VR_der_x + i]);
    for (int i = 0; i < N_STATES; i++) dx[i] = inst->d.real[VR_der_x + i];
    return STATUS_OK;
}

Status instance_get_nominals(Instance *inst, FmiFunction fn, double nominal[], size_t nx)
{
    if (instance_check_count(inst, fn, nx, N_STATES, nominal, "nx") != STATUS_OK) return STATUS_ERROR;
    model_nominals(&inst->d, nominal);
    return STATUS_OK;
}

/* ------------------------------------------------------------------ Co-Simulation */

Status instance_do_step(Instance *inst, FmiFunction fn, double current, double h)
{
    if (!isfinite(current) || !isfinite(h) || h < 0.0)
        return instance_error(inst, fn, "currentCommunicationPoint = %g and communicationStepSize = %g must be finite, "
                                        "the step size >= 0", current, h);
    inst->d.time = current;  /* the master's clock; the model is autonomous */
    ModelMessage m;
    if (h > 0.0 && model_step(&inst->d, h, &m)) return instance_error(inst, fn, "%s", m.text);
    inst->d.time = current + h;
    inst->current = 1;
    return STATUS_OK;
}

/* ------------------------------------------------------------------ FMU states */

static Snapshot *as_snapshot(void *state) { return state && ((Snapshot *)state)->tag == SNAPSHOT_TAG ? (Snapshot *)state : NULL; }

/* Into *state (an FMU state of this FMU, overwritten, or NULL: a new one) the instance's interface
 * with the given mode, prepared flag and model data. */
static Status store_snapshot(Instance *inst, FmiFunction fn, void **state, int mode, int prepared, const ModelData *d)
{
    Snapshot *s = NULL;
    if (*state) {
        s = as_snapshot(*state);
        if (!s) return instance_error(inst, fn, "*FMUstate is neither NULL nor an FMU state of this FMU");
    } else {
        s = new_snapshot(inst);
        if (!s) return instance_error(inst, fn, "out of memory");
    }
    s->interface = inst->interface;
    s->mode = mode;
    s->prepared = prepared;
    s->d = *d;
    *state = s;
    return STATUS_OK;
}

Status instance_get_fmu_state(Instance *inst, FmiFunction fn, void **state)
{
    if (!state) return instance_error(inst, fn, "NULL FMUstate pointer");
    return store_snapshot(inst, fn, state, inst->mode, inst->prepared, &inst->d);
}

Status instance_set_fmu_state(Instance *inst, FmiFunction fn, void *state)
{
    const Snapshot *s = as_snapshot(state);
    if (!s) return instance_error(inst, fn, "not an FMU state of this FMU (NULL or freed)");
    if (s->interface != inst->interface)
        return instance_error(inst, fn, "an FMU state of a %s instance cannot be restored into a %s instance",
                              interface_name(s->interface), interface_name(inst->interface));
    inst->d = s->d;
    inst->mode = s->mode;
    inst->prepared = s->prepared;
    inst->current = 0;
    return STATUS_OK;
}

Status instance_free_fmu_state(Instance *inst, FmiFunction fn, void **state)
{
    if (!state || !*state) return STATUS_OK;
    Snapshot *s = as_snapshot(*state);
    if (!s) return instance_error(inst, fn, "not an FMU state of this FMU (already freed?)");
    unlink_snapshot(s);
    s->tag = 0;
    free(s);
    *state = NULL;
    return STATUS_OK;
}

/* Serialized layout: a header of HEADER_WORDS 32-bit words, then the payload (mode, prepared,
 * ModelData, which holds numbers only).  The checksum (CRC-32) covers the payload. */
#define SERIAL_MAGIC 0x494E5356u /* "INSV" */
#define SERIAL_FORMAT 2u         /* 1: without interface and checksum */
enum { H_MAGIC, H_FORMAT, H_FMI_VERSION, H_INTERFACE, H_PAYLOAD, H_CHECKSUM, HEADER_WORDS };
#define PAYLOAD_SIZE (2 * sizeof(int) + sizeof(ModelData))
#define SERIAL_SIZE (HEADER_WORDS * sizeof(unsigned) + PAYLOAD_SIZE)

static unsigned crc32(const unsigned char *p, size_t n)
{
    unsigned c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return ~c;
}

Status instance_serialized_size(Instance *inst, FmiFunction fn, void *state, size_t *size)
{
    if (!as_snapshot(state) || !size) return instance_error(inst, fn, "NULL or unknown FMU state, or NULL size");
    *size = SERIAL_SIZE;
    return STATUS_OK;
}

Status instance_serialize(Instance *inst, FmiFunction fn, void *state, unsigned char *buffer, size_t size)
{
    const Snapshot *s = as_snapshot(state);
    if (!s || !buffer) return instance_error(inst, fn, "NULL or unknown FMU state, or NULL buffer");
    if (size < SERIAL_SIZE) return instance_error(inst, fn, "buffer of %zu bytes, %zu needed", size, (size_t)SERIAL_SIZE);
    unsigned char *payload = buffer + HEADER_WORDS * sizeof(unsigned);
    memcpy(payload, &s->mode, sizeof s->mode);
    memcpy(payload + sizeof(int), &s->prepared, sizeof s->prepared);
    memcpy(payload + 2 * sizeof(int), &s->d, sizeof s->d);
    unsigned header[HEADER_WORDS];
    header[H_MAGIC] = SERIAL_MAGIC;
    header[H_FORMAT] = SERIAL_FORMAT;
    header[H_FMI_VERSION] = (unsigned)inst->fmi_version;
    header[H_INTERFACE] = (unsigned)s->interface;
    header[H_PAYLOAD] = (unsigned)PAYLOAD_SIZE;
    header[H_CHECKSUM] = crc32(payload, PAYLOAD_SIZE);
    memcpy(buffer, header, sizeof header);
    return STATUS_OK;
}

Status instance_deserialize(Instance *inst, FmiFunction fn, const unsigned char *buffer, size_t size, void **state)
{
    if (!buffer || !state) return instance_error(inst, fn, "NULL argument");
    if (size != SERIAL_SIZE)
        return instance_error(inst, fn, "%zu bytes, a serialized state of this FMU has %zu", size, (size_t)SERIAL_SIZE);
    unsigned header[HEADER_WORDS];
    memcpy(header, buffer, sizeof header);
    if (header[H_MAGIC] != SERIAL_MAGIC || header[H_FORMAT] != SERIAL_FORMAT || header[H_PAYLOAD] != PAYLOAD_SIZE)
        return instance_error(inst, fn, "not an InsectHover state of this version (magic %08x, format %u, payload %u bytes)",
                              header[H_MAGIC], header[H_FORMAT], header[H_PAYLOAD]);
    if (header[H_FMI_VERSION] != (unsigned)inst->fmi_version)
        return instance_error(inst, fn, "a state of the FMI %u build, this is FMI %d", header[H_FMI_VERSION], inst->fmi_version);
    if (header[H_INTERFACE] != (unsigned)inst->interface)
        return instance_error(inst, fn, "a state of a %s instance cannot be restored into a %s instance",
                              header[H_INTERFACE] == INTERFACE_ME ? "Model Exchange" : "Co-Simulation",
                              interface_name(inst->interface));
    const unsigned char *payload = buffer + sizeof header;
    if (crc32(payload, PAYLOAD_SIZE) != header[H_CHECKSUM])
        return instance_error(inst, fn, "checksum mismatch: the serialized state is damaged");
    Snapshot tmp;
    memcpy(&tmp.mode, payload, sizeof tmp.mode);
    memcpy(&tmp.prepared, payload + sizeof(int), sizeof tmp.prepared);
    memcpy(&tmp.d, payload + 2 * sizeof(int), sizeof tmp.d);
    const int modes = MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_TERMINATED
                      | (inst->interface == INTERFACE_ME ? MODE_EVENT | MODE_CONTINUOUS : MODE_STEP);
    if (!(tmp.mode & modes) || (tmp.mode & (tmp.mode - 1)) || (tmp.prepared != 0 && tmp.prepared != 1))
        return instance_error(inst, fn, "corrupted state (instance mode %d)", tmp.mode);
    /* The values it holds must be admissible; the calculated ones (outputs, derivatives) are
     * recomputed after the restore and not checked, so the FMU accepts every state it wrote. */
    ModelData check = tmp.d;
    for (unsigned vr = 0; vr < N_REALS; vr++)
        if (real_kind(vr) == K_CALCULATED && !is_state_vr(vr)) check.real[vr] = 0.0;
    ModelMessage m;
    if (model_check_snapshot(&check, &m)) return instance_error(inst, fn, "corrupted state: %s", m.text);
    if (tmp.prepared && model_check_prepared(&tmp.d, &m)) return instance_error(inst, fn, "corrupted state: %s", m.text);
    return store_snapshot(inst, fn, state, tmp.mode, tmp.prepared, &tmp.d);
}
