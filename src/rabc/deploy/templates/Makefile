# Build the example loop and the replay check, with the flags rabc tests the
# export with. -ffp-contract=off keeps every multiply and add rounded on its own:
# without it GCC's default (GNU) mode fuses them into FMA instructions where the
# target has them, and the command differs from rabc's from the first samples.
CC ?= cc
CFLAGS ?= ${cflags}
CHECKFLAGS = ${checkflags}

all: example replay

example: main.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ main.c ${objs} -lm

replay: replay.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ replay.c ${objs} -lm

bench: bench.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ bench.c ${objs} -lm

# every source compiles with -Wmissing-prototypes -Wmissing-declarations -Werror
check: main.c replay.c bench.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) $$(CHECKFLAGS) -c -o /dev/null ${P}.c
	$$(CC) $$(CFLAGS) $$(CHECKFLAGS) -c -o /dev/null ${core}.c${est_check}
	$$(CC) $$(CFLAGS) $$(CHECKFLAGS) -c -o /dev/null main.c
	$$(CC) $$(CFLAGS) $$(CHECKFLAGS) -c -o /dev/null replay.c
	$$(CC) $$(CFLAGS) $$(CHECKFLAGS) -c -o /dev/null bench.c

clean:
	rm -f example replay bench

.PHONY: all check clean
