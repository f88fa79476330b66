# The C API's example (docs/c-api.md): a simulated 1 kHz haptic device. tests/install_consumer
# builds the same file against the installed package.
add_executable(haptic_loop haptic_loop.c)
set_target_properties(haptic_loop PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_link_libraries(haptic_loop PRIVATE gf_capi Threads::Threads m)
