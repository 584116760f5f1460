// Decodes an LCM-encoded message file the way lcm-spy does: finds the Java class by fingerprint in
// lcm.spy.LCMTypeDatabase (which scans $CLASSPATH, where shoal's types jar is), constructs it from the
// bytes, and prints every public instance field as `name=value`, one per line.
//
// Usage: CLASSPATH=types.jar java -cp /usr/share/java/lcm.jar:. ShoalSpyCheck FILE
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.nio.ByteBuffer;
import java.nio.file.Files;
import java.nio.file.Paths;
import java.util.Arrays;

public class ShoalSpyCheck {
    public static void main(String[] args) throws Exception {
        byte[] data = Files.readAllBytes(Paths.get(args[0]));
        long fingerprint = ByteBuffer.wrap(data, 0, 8).getLong();
        lcm.spy.LCMTypeDatabase db = new lcm.spy.LCMTypeDatabase();
        Class<?> cls = db.getClassByFingerprint(fingerprint);
        if (cls == null) {
            System.err.println("lcm-spy type database has no class for fingerprint "
                    + Long.toHexString(fingerprint));
            System.exit(2);
        }
        Object msg = cls.getConstructor(byte[].class).newInstance((Object) data);
        System.out.println("class=" + cls.getName());
        for (Field f : cls.getFields()) {
            if (Modifier.isStatic(f.getModifiers())) {
                continue;
            }
            System.out.println(f.getName() + "=" + show(f.get(msg)));
        }
    }

    static String show(Object v) {
        if (v == null) {
            return "null";
        }
        if (v instanceof Object[]) {
            Object[] a = (Object[]) v;
            StringBuilder sb = new StringBuilder("[");
            for (int i = 0; i < a.length; i++) {
                if (i > 0) {
                    sb.append(", ");
                }
                sb.append(show(a[i]));
            }
            return sb.append("]").toString();
        }
        if (v.getClass().isArray()) {
            return Arrays.deepToString(new Object[] {v}).replaceAll("^\\[|\\]$", "");
        }
        if (v.getClass().getName().startsWith("shoal.")) {
            StringBuilder sb = new StringBuilder("{");
            boolean first = true;
            for (Field f : v.getClass().getFields()) {
                if (Modifier.isStatic(f.getModifiers())) {
                    continue;
                }
                if (!first) {
                    sb.append(", ");
                }
                first = false;
                try {
                    sb.append(f.getName()).append("=").append(show(f.get(v)));
                } catch (IllegalAccessException e) {
                    sb.append(f.getName()).append("=?");
                }
            }
            return sb.append("}").toString();
        }
        return v.toString();
    }
}
