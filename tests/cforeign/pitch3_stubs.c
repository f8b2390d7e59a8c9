/* The FMI 3.0 functions pitch3.c does not support: each returns fmi3Error. They exist
 * because an importer may look every function of the standard up when it loads the
 * library; none is called by a co-simulation that uses only Float64 variables and no
 * FMU state. (Defined without the prototypes: only the symbol matters.)
 */
#define ERROR 3

int fmi3ActivateModelPartition(void) { return ERROR; }
int fmi3CompletedIntegratorStep(void) { return ERROR; }
int fmi3DeserializeFMUState(void) { return ERROR; }
int fmi3EnterConfigurationMode(void) { return ERROR; }
int fmi3EnterContinuousTimeMode(void) { return ERROR; }
int fmi3EnterEventMode(void) { return ERROR; }
int fmi3EnterStepMode(void) { return ERROR; }
int fmi3EvaluateDiscreteStates(void) { return ERROR; }
int fmi3ExitConfigurationMode(void) { return ERROR; }
int fmi3FreeFMUState(void) { return ERROR; }
int fmi3GetAdjointDerivative(void) { return ERROR; }
int fmi3GetBinary(void) { return ERROR; }
int fmi3GetBoolean(void) { return ERROR; }
int fmi3GetClock(void) { return ERROR; }
int fmi3GetContinuousStateDerivatives(void) { return ERROR; }
int fmi3GetContinuousStates(void) { return ERROR; }
int fmi3GetDirectionalDerivative(void) { return ERROR; }
int fmi3GetEventIndicators(void) { return ERROR; }
int fmi3GetFMUState(void) { return ERROR; }
int fmi3GetFloat32(void) { return ERROR; }
int fmi3GetInt16(void) { return ERROR; }
int fmi3GetInt32(void) { return ERROR; }
int fmi3GetInt64(void) { return ERROR; }
int fmi3GetInt8(void) { return ERROR; }
int fmi3GetIntervalDecimal(void) { return ERROR; }
int fmi3GetIntervalFraction(void) { return ERROR; }
int fmi3GetNominalsOfContinuousStates(void) { return ERROR; }
int fmi3GetNumberOfContinuousStates(void) { return ERROR; }
int fmi3GetNumberOfEventIndicators(void) { return ERROR; }
int fmi3GetNumberOfVariableDependencies(void) { return ERROR; }
int fmi3GetOutputDerivatives(void) { return ERROR; }
int fmi3GetShiftDecimal(void) { return ERROR; }
int fmi3GetShiftFraction(void) { return ERROR; }
int fmi3GetString(void) { return ERROR; }
int fmi3GetUInt16(void) { return ERROR; }
int fmi3GetUInt32(void) { return ERROR; }
int fmi3GetUInt64(void) { return ERROR; }
int fmi3GetUInt8(void) { return ERROR; }
int fmi3GetVariableDependencies(void) { return ERROR; }
void *fmi3InstantiateModelExchange(void) { return 0; }
void *fmi3InstantiateScheduledExecution(void) { return 0; }
int fmi3SerializeFMUState(void) { return ERROR; }
int fmi3SerializedFMUStateSize(void) { return ERROR; }
int fmi3SetBinary(void) { return ERROR; }
int fmi3SetBoolean(void) { return ERROR; }
int fmi3SetClock(void) { return ERROR; }
int fmi3SetContinuousStates(void) { return ERROR; }
int fmi3SetFMUState(void) { return ERROR; }
int fmi3SetFloat32(void) { return ERROR; }
int fmi3SetInt16(void) { return ERROR; }
int fmi3SetInt32(void) { return ERROR; }
int fmi3SetInt64(void) { return ERROR; }
int fmi3SetInt8(void) { return ERROR; }
int fmi3SetIntervalDecimal(void) { return ERROR; }
int fmi3SetIntervalFraction(void) { return ERROR; }
int fmi3SetShiftDecimal(void) { return ERROR; }
int fmi3SetShiftFraction(void) { return ERROR; }
int fmi3SetString(void) { return ERROR; }
int fmi3SetTime(void) { return ERROR; }
int fmi3SetUInt16(void) { return ERROR; }
int fmi3SetUInt32(void) { return ERROR; }
int fmi3SetUInt64(void) { return ERROR; }
int fmi3SetUInt8(void) { return ERROR; }
int fmi3UpdateDiscreteStates(void) { return ERROR; }
