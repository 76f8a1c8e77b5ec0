# Cortex-M7 with its double-precision FPU (STM32H7 of Pixhawk 6-class flight controllers),
# Arm's GNU toolchain and newlib: cmake -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake.
# Written by `quadcbf generate` (codegen/library.py). Executables link newlib's nosys stubs
# (the example's printf goes nowhere: a firmware brings its own start-up and I/O).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(QUADCBF_CPU_FLAGS "-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard")
set(CMAKE_C_FLAGS_INIT "${QUADCBF_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nosys.specs -Wl,--gc-sections")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
